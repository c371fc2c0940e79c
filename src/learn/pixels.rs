//! Pixel replay: the replay buffer of the image setting, frames stored as
//! bytes and bounded in bytes (paper Appendix D–F; the reference stores
//! 64 × 64 × 3 frames).
//!
//! # Layout
//!
//! Three FIFO rings, each addressed by a serial number (slot = serial mod
//! capacity), so that eviction is a moving start:
//!
//! - **frames**: 64 · 64 · 3 bytes each (`u8`, not `f32`: 12 KiB a frame,
//!   a quarter of the float frame), at most `frame_capacity` of them, which
//!   is the byte bound divided by the frame size. A step's state frame is
//!   not stored again when it equals the previous step's next frame (the
//!   frame the episode went on from): within an episode each step adds one
//!   frame, not two.
//! - **steps**: the serials of the state and next frames, the action and
//!   the truncation flag.
//! - **transitions**: the step's serial, goal, reward and terminal flag,
//!   one per label, as in [`super::replay`] (hindsight relabeling stores
//!   several per step), at most `capacity` of them.
//!
//! When a new frame overwrites the oldest, the steps that read it leave the
//! ring, and with them their transitions: every held transition can be
//! sampled whole. So a buffer holds the last `capacity` transitions or the
//! transitions of the last `frame_capacity` frames, whichever is fewer.
//!
//! # File format
//!
//! Raw little-endian: the magic `HALPIXR1`, eleven `u64`s (capacity, frame
//! capacity, frames held, first frame serial, steps held, first step
//! serial, transitions held, first transition serial, total pushed, and two
//! zeros reserved), then frames, steps and transitions oldest first. Written
//! to a temporary sibling and renamed into place.
//!
//! ```
//! use hal::learn::{pixels::PixelReplay, replay::Label};
//! use hal::learn::convnet::FRAME_BYTES;
//! use rand::SeedableRng;
//! let mut buf = PixelReplay::new(1000, 100 * FRAME_BYTES).unwrap();
//! let (a, b) = (vec![0u8; FRAME_BYTES], vec![255u8; FRAME_BYTES]);
//! let label = Label { goal: 7, reward: 1.0, terminated: false };
//! buf.push_step(&a, 3, &b, false, &[label]).unwrap();
//! buf.push_step(&b, 4, &a, false, &[label]).unwrap(); // goes on from b: one new frame
//! assert_eq!(buf.frames(), 3);
//! let batch = buf.sample(4, &mut rand_chacha::ChaCha8Rng::seed_from_u64(0)).unwrap();
//! assert_eq!(batch.states.len(), 4 * FRAME_BYTES);
//! ```

use super::convnet::FRAME_BYTES;
use super::replay::{save_atomic, uniform_picks, Batch, Label, ReplayBuffer, ReplayError, StepStore};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::io::{Read, Write};
use std::path::Path;

const MAGIC: &[u8; 8] = b"HALPIXR1";
const HEADER: usize = 8 + 11 * 8;
// bytes per stored step (two u64 frame serials, the action, the flag) and transition
const STEP_BYTES: usize = 8 + 8 + 4 + 1;
const TRANSITION_BYTES: usize = 8 + 4 + 4 + 1;

/// A uniformly sampled minibatch of pixel transitions: its `states` and
/// `next_states` are `[size × 64·64·3]` frames.
pub type PixelBatch = Batch<u8>;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Step {
    frame: u64,
    next: u64,
    action: u32,
    truncated: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Stored {
    step: u64,
    label: Label,
}

/// The pixel replay buffer (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct PixelReplay {
    capacity: usize,
    frame_capacity: usize,
    /// the ring of frames; slot = serial mod frame_capacity
    frame_data: Vec<u8>,
    first_frame: u64,
    end_frame: u64,
    steps: VecDeque<Step>,
    first_step: u64,
    transitions: VecDeque<Stored>,
    first_transition: u64,
    pushed: u64,
}

impl PixelReplay {
    /// An empty buffer of at most `capacity` transitions whose frames take
    /// at most `max_bytes` (at least two frames).
    pub fn new(capacity: usize, max_bytes: usize) -> Result<PixelReplay, ReplayError> {
        if capacity == 0 || capacity > u32::MAX as usize {
            return Err(ReplayError::Invalid { what: "capacity", value: capacity, max: u32::MAX as usize });
        }
        let frame_capacity = max_bytes / FRAME_BYTES;
        if frame_capacity < 2 {
            return Err(ReplayError::TooFewBytes { bytes: max_bytes, frame: FRAME_BYTES });
        }
        Ok(PixelReplay {
            capacity,
            frame_capacity,
            frame_data: Vec::new(),
            first_frame: 0,
            end_frame: 0,
            steps: VecDeque::new(),
            first_step: 0,
            transitions: VecDeque::new(),
            first_transition: 0,
            pushed: 0,
        })
    }

    /// Capacity in transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    /// Frames the byte bound allows.
    pub fn frame_capacity(&self) -> usize {
        self.frame_capacity
    }
    /// Transitions held.
    pub fn len(&self) -> usize {
        self.transitions.len()
    }
    /// Whether no transition is held.
    pub fn is_empty(&self) -> bool {
        self.transitions.is_empty()
    }
    /// Environment steps held.
    pub fn steps(&self) -> usize {
        self.steps.len()
    }
    /// Frames held.
    pub fn frames(&self) -> usize {
        (self.end_frame - self.first_frame) as usize
    }
    /// Transitions pushed since creation (including evicted ones).
    pub fn total_pushed(&self) -> u64 {
        self.pushed
    }
    /// Bytes the buffer holds now: frames, steps and transitions.
    pub fn bytes(&self) -> usize {
        self.frame_data.len() + self.steps.len() * STEP_BYTES + self.transitions.len() * TRANSITION_BYTES
    }
    /// Bytes the buffer holds when full (what a run should plan for).
    pub fn max_bytes(&self) -> usize {
        self.frame_capacity * FRAME_BYTES
            + self.frame_capacity.min(self.capacity) * STEP_BYTES
            + self.capacity * TRANSITION_BYTES
    }

    fn frame(&self, serial: u64) -> &[u8] {
        let s = (serial % self.frame_capacity as u64) as usize;
        &self.frame_data[s * FRAME_BYTES..(s + 1) * FRAME_BYTES]
    }

    /// Append a frame, evicting the oldest (and the steps that read it) when full.
    fn push_frame(&mut self, frame: &[u8]) -> u64 {
        let serial = self.end_frame;
        if self.frames() < self.frame_capacity {
            self.frame_data.extend_from_slice(frame);
        } else {
            let s = (serial % self.frame_capacity as u64) as usize;
            self.frame_data[s * FRAME_BYTES..(s + 1) * FRAME_BYTES].copy_from_slice(frame);
            self.first_frame += 1;
            while self.steps.front().is_some_and(|st| st.frame < self.first_frame) {
                self.steps.pop_front();
                self.first_step += 1;
            }
            while self.transitions.front().is_some_and(|t| t.step < self.first_step) {
                self.transitions.pop_front();
                self.first_transition += 1;
            }
        }
        self.end_frame += 1;
        serial
    }

    /// Store one environment step with its labels (the original goal and
    /// every relabeled one). `frame` and `next_frame` are 64 · 64 · 3 bytes;
    /// a `frame` equal to the previous step's next frame is shared with it.
    /// Returns the number of transitions added.
    pub fn push_step(
        &mut self,
        frame: &[u8],
        action: u32,
        next_frame: &[u8],
        truncated: bool,
        labels: &[Label],
    ) -> Result<usize, ReplayError> {
        if frame.len() != FRAME_BYTES {
            return Err(ReplayError::FrameBytes { which: "frame", got: frame.len(), want: FRAME_BYTES });
        }
        if next_frame.len() != FRAME_BYTES {
            return Err(ReplayError::FrameBytes { which: "next frame", got: next_frame.len(), want: FRAME_BYTES });
        }
        if labels.is_empty() {
            return Err(ReplayError::NoLabels);
        }
        if labels.len() > self.capacity {
            return Err(ReplayError::TooManyLabels { got: labels.len(), capacity: self.capacity });
        }
        let shared = self.steps.back().map(|st| st.next).filter(|&n| self.frame(n) == frame);
        let state = match shared {
            Some(n) => n,
            None => self.push_frame(frame),
        };
        let next = self.push_frame(next_frame);
        // the state frame is still held: the ring holds two frames at least
        debug_assert!(state >= self.first_frame);
        self.steps.push_back(Step { frame: state, next, action, truncated });
        let step = self.first_step + self.steps.len() as u64 - 1;
        for &label in labels {
            if self.transitions.len() == self.capacity {
                self.transitions.pop_front();
                self.first_transition += 1;
            }
            self.transitions.push_back(Stored { step, label });
        }
        self.pushed += labels.len() as u64;
        Ok(labels.len())
    }

    /// A minibatch of `size` transitions drawn uniformly with replacement.
    pub fn sample(&self, size: usize, rng: &mut ChaCha8Rng) -> Result<PixelBatch, ReplayError> {
        Ok(self.gather(&uniform_picks(self.len(), size, rng)?))
    }

    /// The held transitions at positions `picks` (oldest first, each `< len()`).
    pub fn gather(&self, picks: &[usize]) -> PixelBatch {
        let mut b = PixelBatch::with_capacity(picks.len(), FRAME_BYTES);
        for &i in picks {
            let t = self.transitions[i];
            let st = self.steps[(t.step - self.first_step) as usize];
            b.push(self.frame(st.frame), st.action, self.frame(st.next), st.truncated, t.label);
        }
        b
    }

    /// Write the buffer to `path` atomically (temporary file + rename).
    pub fn save(&self, path: &Path) -> Result<(), ReplayError> {
        let header = [
            self.capacity as u64,
            self.frame_capacity as u64,
            self.frames() as u64,
            self.first_frame,
            self.steps.len() as u64,
            self.first_step,
            self.transitions.len() as u64,
            self.first_transition,
            self.pushed,
            0,
            0,
        ];
        let mut bytes = Vec::with_capacity(HEADER + self.bytes());
        bytes.extend_from_slice(MAGIC);
        header.iter().for_each(|v| bytes.extend_from_slice(&v.to_le_bytes()));
        for serial in self.first_frame..self.end_frame {
            bytes.extend_from_slice(self.frame(serial));
        }
        for st in &self.steps {
            bytes.extend_from_slice(&st.frame.to_le_bytes());
            bytes.extend_from_slice(&st.next.to_le_bytes());
            bytes.extend_from_slice(&st.action.to_le_bytes());
            bytes.push(st.truncated as u8);
        }
        for t in &self.transitions {
            bytes.extend_from_slice(&t.step.to_le_bytes());
            bytes.extend_from_slice(&t.label.goal.to_le_bytes());
            bytes.extend_from_slice(&t.label.reward.to_le_bytes());
            bytes.push(t.label.terminated as u8);
        }
        save_atomic(path, |w| w.write_all(&bytes))
    }

    /// Read a buffer written by [`Self::save`]; a damaged or foreign file is
    /// an error that says what is wrong, never a buffer that samples garbage.
    pub fn load(path: &Path) -> Result<PixelReplay, ReplayError> {
        let p = path.display().to_string();
        let io = |error| ReplayError::Io { path: p.clone(), error };
        let bad = |reason: String| ReplayError::Format { path: p.clone(), reason };
        let mut data = Vec::new();
        std::fs::File::open(path).and_then(|mut f| f.read_to_end(&mut data)).map_err(io)?;
        if data.len() < HEADER {
            return Err(bad("too short for a pixel replay buffer".into()));
        }
        if &data[..8] != MAGIC {
            return Err(bad("not a pixel replay buffer (bad magic)".into()));
        }
        let u64_at = |at: usize| u64::from_le_bytes(data[at..at + 8].try_into().expect("8 bytes"));
        let h: Vec<u64> = (0..11).map(|i| u64_at(8 + 8 * i)).collect();
        let (cap, fcap, frames, first_frame, steps, first_step, trans, first_transition, pushed) =
            (h[0] as usize, h[1] as usize, h[2] as usize, h[3], h[4] as usize, h[5], h[6] as usize, h[7], h[8]);
        let mut buf = PixelReplay::new(cap, fcap.saturating_mul(FRAME_BYTES)).map_err(|e| bad(e.to_string()))?;
        if frames > fcap || trans > cap || steps > fcap {
            return Err(bad(format!(
                "inconsistent header ({frames} frames of {fcap}, {steps} steps, {trans} transitions of {cap})"
            )));
        }
        let want = HEADER + frames * FRAME_BYTES + steps * STEP_BYTES + trans * TRANSITION_BYTES;
        if data.len() != want {
            return Err(bad(format!("size {} bytes, header implies {want}", data.len())));
        }
        if frames < fcap && first_frame != 0 {
            return Err(bad("a ring that is not full must start at frame 0".into()));
        }
        buf.first_frame = first_frame;
        buf.end_frame = first_frame + frames as u64;
        // frames come oldest first; the ring puts serial s in slot s mod capacity
        buf.frame_data = vec![0; frames * FRAME_BYTES];
        let mut at = HEADER;
        for serial in buf.first_frame..buf.end_frame {
            let s = (serial % fcap as u64) as usize;
            buf.frame_data[s * FRAME_BYTES..(s + 1) * FRAME_BYTES].copy_from_slice(&data[at..at + FRAME_BYTES]);
            at += FRAME_BYTES;
        }
        let live = buf.first_frame..buf.end_frame;
        for _ in 0..steps {
            let st = Step {
                frame: u64_at(at),
                next: u64_at(at + 8),
                action: u32::from_le_bytes(data[at + 16..at + 20].try_into().expect("4 bytes")),
                truncated: data[at + 20] != 0,
            };
            if !live.contains(&st.frame) || !live.contains(&st.next) {
                return Err(bad(format!("a step reads frame {} or {}, outside the frames held", st.frame, st.next)));
            }
            buf.steps.push_back(st);
            at += STEP_BYTES;
        }
        buf.first_step = first_step;
        let held = first_step..first_step + steps as u64;
        for _ in 0..trans {
            let t = Stored {
                step: u64_at(at),
                label: Label {
                    goal: u32::from_le_bytes(data[at + 8..at + 12].try_into().expect("4 bytes")),
                    reward: f32::from_le_bytes(data[at + 12..at + 16].try_into().expect("4 bytes")),
                    terminated: data[at + 16] != 0,
                },
            };
            if !held.contains(&t.step) {
                return Err(bad(format!("a transition refers to step {}, outside the steps held", t.step)));
            }
            buf.transitions.push_back(t);
            at += TRANSITION_BYTES;
        }
        buf.first_transition = first_transition;
        buf.pushed = pushed;
        Ok(buf)
    }
}

/// The low level's replay over either observation: state rows
/// ([`ReplayBuffer`]) or frames ([`PixelReplay`]). A frame enters and leaves
/// as a row of 12,288 numbers, its bytes' values 0–255 (what
/// [`super::qnet::LowNet::Image`] reads), and is held as bytes.
#[derive(Debug, Clone, PartialEq)]
pub enum LowReplay {
    /// state rows of `f32`
    Rows(ReplayBuffer),
    /// frames of bytes
    Pixels(PixelReplay),
}

/// A frame row (values 0–255) as bytes.
pub fn frame_bytes(row: &[f32]) -> Vec<u8> {
    row.iter().map(|&v| v.round().clamp(0.0, 255.0) as u8).collect()
}

fn frame_row(bytes: &[u8]) -> Vec<f32> {
    bytes.iter().map(|&b| f32::from(b)).collect()
}

impl LowReplay {
    /// Transitions held.
    pub fn len(&self) -> usize {
        match self {
            LowReplay::Rows(b) => b.len(),
            LowReplay::Pixels(b) => b.len(),
        }
    }
    /// Whether no transition is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Capacity in transitions.
    pub fn capacity(&self) -> usize {
        match self {
            LowReplay::Rows(b) => b.capacity(),
            LowReplay::Pixels(b) => b.capacity(),
        }
    }
    /// Transitions pushed since creation (including evicted ones).
    pub fn total_pushed(&self) -> u64 {
        match self {
            LowReplay::Rows(b) => b.total_pushed(),
            LowReplay::Pixels(b) => b.total_pushed(),
        }
    }
    /// The row buffer, for what only it supports (prioritized replay).
    pub fn rows(&self) -> Option<&ReplayBuffer> {
        match self {
            LowReplay::Rows(b) => Some(b),
            LowReplay::Pixels(_) => None,
        }
    }
    /// A minibatch of `size` transitions drawn uniformly with replacement, frames as rows.
    pub fn sample(&self, size: usize, rng: &mut ChaCha8Rng) -> Result<Batch, ReplayError> {
        match self {
            LowReplay::Rows(b) => b.sample(size, rng),
            LowReplay::Pixels(b) => {
                let p = b.sample(size, rng)?;
                Ok(Batch {
                    states: frame_row(&p.states),
                    next_states: frame_row(&p.next_states),
                    actions: p.actions,
                    goals: p.goals,
                    rewards: p.rewards,
                    terminated: p.terminated,
                    truncated: p.truncated,
                })
            }
        }
    }
    /// Writes the buffer to `path` (either format, atomically).
    pub fn save(&self, path: &Path) -> Result<(), ReplayError> {
        match self {
            LowReplay::Rows(b) => b.save(path),
            LowReplay::Pixels(b) => b.save(path),
        }
    }
}

impl StepStore for LowReplay {
    fn push_step(
        &mut self,
        state: &[f32],
        action: u32,
        next_state: &[f32],
        truncated: bool,
        labels: &[Label],
    ) -> Result<usize, ReplayError> {
        match self {
            LowReplay::Rows(b) => b.push_step(state, action, next_state, truncated, labels),
            LowReplay::Pixels(b) => {
                b.push_step(&frame_bytes(state), action, &frame_bytes(next_state), truncated, labels)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn frame(v: u8) -> Vec<u8> {
        let mut f = vec![v; FRAME_BYTES];
        f[FRAME_BYTES - 1] = v.wrapping_mul(7); // not constant, so a mix-up shows
        f
    }

    fn label(goal: u32) -> Label {
        Label { goal, reward: goal as f32, terminated: goal.is_multiple_of(2) }
    }

    /// An episode of `n` steps through frames first, first+1, …, first+n.
    fn episode(buf: &mut PixelReplay, first: u8, n: u8) {
        for t in 0..n {
            let (s, s2) = (frame(first + t), frame(first + t + 1));
            buf.push_step(&s, (first + t) as u32, &s2, t + 1 == n, &[label((first + t) as u32)]).unwrap();
        }
    }

    #[test]
    fn an_episode_adds_one_frame_a_step_and_a_new_episode_two() {
        let mut buf = PixelReplay::new(100, 100 * FRAME_BYTES).unwrap();
        episode(&mut buf, 0, 5);
        assert_eq!((buf.steps(), buf.frames()), (5, 6));
        episode(&mut buf, 50, 3); // a reset: its first frame is new
        assert_eq!((buf.steps(), buf.frames()), (8, 10));
        // every transition reads back its own frames
        let b = buf.gather(&(0..buf.len()).collect::<Vec<_>>());
        for (k, &a) in b.actions.iter().enumerate() {
            assert_eq!(&b.states[k * FRAME_BYTES..(k + 1) * FRAME_BYTES], frame(a as u8).as_slice());
            assert_eq!(&b.next_states[k * FRAME_BYTES..(k + 1) * FRAME_BYTES], frame(a as u8 + 1).as_slice());
            assert_eq!(b.goals[k], a);
            assert_eq!(b.terminated[k], a.is_multiple_of(2) as u8 as f32);
        }
        assert_eq!(b.truncated.iter().filter(|&&t| t == 1.0).count(), 2);
        assert_eq!(buf.bytes(), 10 * FRAME_BYTES + 8 * STEP_BYTES + 8 * TRANSITION_BYTES);
    }

    #[test]
    fn the_byte_bound_evicts_steps_with_their_frames() {
        // four frames: an episode of 6 steps keeps its last 3
        let mut buf = PixelReplay::new(100, 4 * FRAME_BYTES + 17).unwrap();
        assert_eq!(buf.frame_capacity(), 4);
        episode(&mut buf, 0, 6);
        assert_eq!((buf.frames(), buf.steps(), buf.len()), (4, 3, 3));
        assert_eq!(buf.total_pushed(), 6);
        let b = buf.gather(&[0, 1, 2]);
        assert_eq!(b.actions, vec![3, 4, 5]);
        for (k, &a) in b.actions.iter().enumerate() {
            assert_eq!(&b.states[k * FRAME_BYTES..(k + 1) * FRAME_BYTES], frame(a as u8).as_slice());
        }
        // the memory never grows past the bound
        assert!(buf.bytes() <= buf.max_bytes());
        assert_eq!(buf.frame_data.len(), 4 * FRAME_BYTES);
    }

    #[test]
    fn the_transition_bound_evicts_the_oldest_labels() {
        let mut buf = PixelReplay::new(5, 100 * FRAME_BYTES).unwrap();
        for t in 0..4u8 {
            buf.push_step(&frame(t), t as u32, &frame(t + 1), false, &[label(1), label(2)]).unwrap();
        }
        assert_eq!(buf.len(), 5);
        let b = buf.gather(&[0, 1, 2, 3, 4]);
        assert_eq!(b.actions, vec![1, 2, 2, 3, 3]);
        assert_eq!(b.goals, vec![2, 1, 2, 1, 2]);
    }

    #[test]
    fn bad_input_is_refused() {
        assert!(PixelReplay::new(0, 10 * FRAME_BYTES).is_err());
        assert!(PixelReplay::new(10, FRAME_BYTES).is_err());
        let mut buf = PixelReplay::new(10, 10 * FRAME_BYTES).unwrap();
        let e = buf.push_step(&[0; 10], 0, &frame(1), false, &[label(1)]).unwrap_err();
        assert!(e.to_string().contains("frame"), "{e}");
        assert!(buf.push_step(&frame(0), 0, &frame(1), false, &[]).is_err());
        assert!(buf.sample(3, &mut ChaCha8Rng::seed_from_u64(0)).is_err());
        assert_eq!(buf.frames(), 0, "nothing stored by a refused step");
    }

    #[test]
    fn save_and_load_round_trip_bit_for_bit_and_refuse_damage() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("pixels.bin");
        for bound in [100, 5] {
            let mut buf = PixelReplay::new(7, bound * FRAME_BYTES).unwrap();
            episode(&mut buf, 0, 6);
            episode(&mut buf, 40, 4);
            buf.save(&path).unwrap();
            let back = PixelReplay::load(&path).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let mut rng2 = rng.clone();
            assert_eq!(back.sample(32, &mut rng).unwrap(), buf.sample(32, &mut rng2).unwrap());
            assert_eq!((back.len(), back.steps(), back.frames()), (buf.len(), buf.steps(), buf.frames()));
            // the loaded buffer goes on as the original would
            let (mut a, mut b) = (buf.clone(), back);
            episode(&mut a, 90, 3);
            episode(&mut b, 90, 3);
            assert_eq!(a, b);
        }
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 1]).unwrap();
        assert!(PixelReplay::load(&path).unwrap_err().to_string().contains("header implies"));
        std::fs::write(&path, [&b"HALRPLY1"[..], &[0u8; HEADER]].concat()).unwrap();
        assert!(PixelReplay::load(&path).unwrap_err().to_string().contains("not a pixel replay buffer"));
        std::fs::write(&path, b"HALPIXR1").unwrap();
        assert!(PixelReplay::load(&path).unwrap_err().to_string().contains("too short"));
    }
}
