//! Replay buffer: fixed capacity, ring, uniform sampling, compact storage,
//! atomic save/load (paper Appendix B: "replay buffer of size 2e6 … minibatch
//! of size 128 randomly sampled from the replay buffer").
//!
//! # Layout
//!
//! Hindsight instruction relabeling ([`super::hir`]) stores many transitions
//! per environment step that differ only in goal, reward and terminal flag.
//! The buffer therefore keeps two rings:
//!
//! - a **step ring** with the state, next state (`f32` rows of a fixed width),
//!   action (`u32`) and truncation flag of each environment step, and
//! - a **transition ring** with, per stored tuple, the step's slot (`u32`),
//!   the goal id (`u32`), the reward (`f32`) and the terminated flag (`u8`).
//!
//! A step is always pushed together with at least one transition
//! ([`ReplayBuffer::push_step`]), and both rings share one capacity, so the
//! live transitions (the last `capacity` pushed) only ever refer to live
//! steps. With the 5-object state of the standard setting and HIR's ~5 labels
//! per step this is about 4× smaller than storing every tuple whole. Both rings
//! grow on demand up to their capacity, so a 2e6 buffer costs only what it
//! holds.
//!
//! # File format
//!
//! Raw little-endian: the magic `HALRPLY1`, then `u64` capacity, state width,
//! steps held, step head, transitions held, transition head, total pushed,
//! then the arrays in their order of declaration. Files are written to a
//! temporary sibling and renamed into place, so a kill never leaves a torn
//! file.
//!
//! ```
//! use hal::learn::replay::{ReplayBuffer, Label};
//! use rand::SeedableRng;
//! let mut buf = ReplayBuffer::new(1000, 2).unwrap();
//! buf.push_step(&[0.0, 1.0], 3, &[1.0, 1.0], false, &[Label { goal: 7, reward: 1.0, terminated: false }]).unwrap();
//! let batch = buf.sample(4, &mut rand_chacha::ChaCha8Rng::seed_from_u64(0)).unwrap();
//! assert_eq!(batch.goals, vec![7; 4]);
//! ```

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::io::{Read, Write};
use std::path::Path;

/// The reward, goal and terminal flag of one stored tuple (the part that
/// relabeling changes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Label {
    /// goal (meaning) id
    pub goal: u32,
    /// reward for reaching the next state under this goal
    pub reward: f32,
    /// whether the next state is terminal for this goal (no bootstrap)
    pub terminated: bool,
}

/// Errors of the replay buffer.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum ReplayError {
    /// Capacity or width zero, or beyond the `u32` slot range.
    #[error("replay buffer: invalid {what} {value} (must be 1..={max})")]
    Invalid {
        /// which parameter
        what: &'static str,
        /// its value
        value: usize,
        /// the largest allowed
        max: usize,
    },
    /// A state row of the wrong width.
    #[error("replay buffer: {which} has {got} features, the buffer stores rows of {want}")]
    Width {
        /// `state` or `next_state`
        which: &'static str,
        /// its length
        got: usize,
        /// the buffer's width
        want: usize,
    },
    /// A frame of the wrong size ([`super::pixels`]).
    #[error("replay buffer: {which} has {got} bytes, a frame is 64 × 64 × 3 = {want}")]
    FrameBytes {
        /// `frame` or `next frame`
        which: &'static str,
        /// its length
        got: usize,
        /// the frame size
        want: usize,
    },
    /// A byte bound too small for the two frames of one step ([`super::pixels`]).
    #[error("replay buffer: a bound of {bytes} bytes holds fewer than two frames of {frame} bytes")]
    TooFewBytes {
        /// the bound
        bytes: usize,
        /// a frame's size
        frame: usize,
    },
    /// A step pushed without any transition.
    #[error("replay buffer: a step must be stored with at least one label (transition)")]
    NoLabels,
    /// More labels for one step than the buffer holds.
    #[error("replay buffer: {got} labels for one step exceed the capacity {capacity}")]
    TooManyLabels {
        /// labels given
        got: usize,
        /// capacity
        capacity: usize,
    },
    /// Sampling from an empty buffer.
    #[error("replay buffer: cannot sample from an empty buffer")]
    Empty,
    /// File input/output.
    #[error("replay buffer file {path}: {error}")]
    Io {
        /// the file
        path: String,
        /// the cause
        error: std::io::Error,
    },
    /// A file that is not a replay buffer or is damaged.
    #[error("replay buffer file {path}: {reason}")]
    Format {
        /// the file
        path: String,
        /// what is wrong
        reason: String,
    },
}

/// A uniformly sampled minibatch, in flat row-major arrays: state rows of
/// `f32` here, 64 × 64 × 3 frames of bytes in [`super::pixels`].
#[derive(Debug, Clone, PartialEq)]
pub struct Batch<S = f32> {
    /// `[size × width]` states
    pub states: Vec<S>,
    /// actions
    pub actions: Vec<u32>,
    /// goal ids
    pub goals: Vec<u32>,
    /// rewards
    pub rewards: Vec<f32>,
    /// `[size × width]` next states
    pub next_states: Vec<S>,
    /// 1.0 where the next state is terminal (no bootstrap), else 0.0
    pub terminated: Vec<f32>,
    /// 1.0 where the episode was cut by its time limit (still bootstrapped)
    pub truncated: Vec<f32>,
}

impl<S> Batch<S> {
    /// An empty batch with room for `size` tuples of `width`-wide states.
    pub fn with_capacity(size: usize, width: usize) -> Batch<S> {
        Batch {
            states: Vec::with_capacity(size * width),
            actions: Vec::with_capacity(size),
            goals: Vec::with_capacity(size),
            rewards: Vec::with_capacity(size),
            next_states: Vec::with_capacity(size * width),
            terminated: Vec::with_capacity(size),
            truncated: Vec::with_capacity(size),
        }
    }
    /// Append one tuple.
    pub fn push(&mut self, state: &[S], action: u32, next_state: &[S], truncated: bool, label: Label)
    where
        S: Copy,
    {
        self.states.extend_from_slice(state);
        self.next_states.extend_from_slice(next_state);
        self.actions.push(action);
        self.truncated.push(truncated as u8 as f32);
        self.goals.push(label.goal);
        self.rewards.push(label.reward);
        self.terminated.push(label.terminated as u8 as f32);
    }
    /// Number of tuples.
    pub fn len(&self) -> usize {
        self.actions.len()
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
}

/// Where an episode's steps are stored with their labels ([`super::hir::store_episode`]).
pub trait StepStore {
    /// Store one environment step with its labels; returns the number of transitions added.
    fn push_step(
        &mut self,
        state: &[f32],
        action: u32,
        next_state: &[f32],
        truncated: bool,
        labels: &[Label],
    ) -> Result<usize, ReplayError>;
}

impl StepStore for ReplayBuffer {
    fn push_step(
        &mut self,
        state: &[f32],
        action: u32,
        next_state: &[f32],
        truncated: bool,
        labels: &[Label],
    ) -> Result<usize, ReplayError> {
        ReplayBuffer::push_step(self, state, action, next_state, truncated, labels)
    }
}

/// One stored tuple, read back whole (for tests and inspection).
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// state row
    pub state: Vec<f32>,
    /// action
    pub action: u32,
    /// goal, reward, terminated
    pub label: Label,
    /// next state row
    pub next_state: Vec<f32>,
    /// time-limit cut
    pub truncated: bool,
}

/// The replay buffer (see the module docs for its layout).
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayBuffer {
    capacity: usize,
    width: usize,
    // step ring
    states: Vec<f32>,
    next_states: Vec<f32>,
    actions: Vec<u32>,
    truncated: Vec<u8>,
    step_head: usize,
    // transition ring
    t_step: Vec<u32>,
    t_goal: Vec<u32>,
    t_reward: Vec<f32>,
    t_terminated: Vec<u8>,
    t_head: usize,
    pushed: u64,
}

const MAGIC: &[u8; 8] = b"HALRPLY1";

impl ReplayBuffer {
    /// An empty buffer of `capacity` transitions over state rows of `width` floats.
    pub fn new(capacity: usize, width: usize) -> Result<ReplayBuffer, ReplayError> {
        if capacity == 0 || capacity > u32::MAX as usize {
            return Err(ReplayError::Invalid { what: "capacity", value: capacity, max: u32::MAX as usize });
        }
        if width == 0 || width > 1 << 20 {
            return Err(ReplayError::Invalid { what: "state width", value: width, max: 1 << 20 });
        }
        Ok(ReplayBuffer {
            capacity,
            width,
            states: Vec::new(),
            next_states: Vec::new(),
            actions: Vec::new(),
            truncated: Vec::new(),
            step_head: 0,
            t_step: Vec::new(),
            t_goal: Vec::new(),
            t_reward: Vec::new(),
            t_terminated: Vec::new(),
            t_head: 0,
            pushed: 0,
        })
    }

    /// Capacity in transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    /// Width of a state row.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Transitions held.
    pub fn len(&self) -> usize {
        self.t_goal.len()
    }
    /// Whether no transition is held.
    pub fn is_empty(&self) -> bool {
        self.t_goal.is_empty()
    }
    /// Environment steps held.
    pub fn steps(&self) -> usize {
        self.actions.len()
    }
    /// Transitions pushed since creation (including evicted ones).
    pub fn total_pushed(&self) -> u64 {
        self.pushed
    }

    /// Store one environment step with its labels (the original goal and
    /// every relabeled one). Returns the number of transitions added.
    pub fn push_step(
        &mut self,
        state: &[f32],
        action: u32,
        next_state: &[f32],
        truncated: bool,
        labels: &[Label],
    ) -> Result<usize, ReplayError> {
        if state.len() != self.width {
            return Err(ReplayError::Width { which: "state", got: state.len(), want: self.width });
        }
        if next_state.len() != self.width {
            return Err(ReplayError::Width { which: "next_state", got: next_state.len(), want: self.width });
        }
        if labels.is_empty() {
            return Err(ReplayError::NoLabels);
        }
        if labels.len() > self.capacity {
            return Err(ReplayError::TooManyLabels { got: labels.len(), capacity: self.capacity });
        }
        let w = self.width;
        let slot = if self.actions.len() < self.capacity {
            self.states.extend_from_slice(state);
            self.next_states.extend_from_slice(next_state);
            self.actions.push(action);
            self.truncated.push(truncated as u8);
            self.actions.len() - 1
        } else {
            let s = self.step_head;
            self.states[s * w..(s + 1) * w].copy_from_slice(state);
            self.next_states[s * w..(s + 1) * w].copy_from_slice(next_state);
            self.actions[s] = action;
            self.truncated[s] = truncated as u8;
            self.step_head = (s + 1) % self.capacity;
            s
        };
        for l in labels {
            if self.t_goal.len() < self.capacity {
                self.t_step.push(slot as u32);
                self.t_goal.push(l.goal);
                self.t_reward.push(l.reward);
                self.t_terminated.push(l.terminated as u8);
            } else {
                let i = self.t_head;
                self.t_step[i] = slot as u32;
                self.t_goal[i] = l.goal;
                self.t_reward[i] = l.reward;
                self.t_terminated[i] = l.terminated as u8;
                self.t_head = (i + 1) % self.capacity;
            }
        }
        self.pushed += labels.len() as u64;
        Ok(labels.len())
    }

    /// The `i`-th held transition, oldest first.
    pub fn get(&self, i: usize) -> Option<Transition> {
        if i >= self.len() {
            return None;
        }
        let j = if self.len() < self.capacity { i } else { (self.t_head + i) % self.capacity };
        Some(self.raw(j))
    }

    fn raw(&self, j: usize) -> Transition {
        let s = self.t_step[j] as usize;
        let w = self.width;
        Transition {
            state: self.states[s * w..(s + 1) * w].to_vec(),
            action: self.actions[s],
            label: Label { goal: self.t_goal[j], reward: self.t_reward[j], terminated: self.t_terminated[j] != 0 },
            next_state: self.next_states[s * w..(s + 1) * w].to_vec(),
            truncated: self.truncated[s] != 0,
        }
    }

    /// A minibatch of `size` transitions drawn uniformly with replacement.
    pub fn sample(&self, size: usize, rng: &mut ChaCha8Rng) -> Result<Batch, ReplayError> {
        Ok(self.gather(&uniform_picks(self.len(), size, rng)?))
    }

    /// The transitions in ring slots `slots` (each `< len()`) as a minibatch;
    /// slots are what [`Self::last_slots`] names, and what prioritized
    /// sampling ([`super::per`]) draws.
    pub fn gather(&self, slots: &[usize]) -> Batch {
        let w = self.width;
        let mut b = Batch::with_capacity(slots.len(), w);
        for &j in slots {
            let s = self.t_step[j] as usize;
            let label = Label { goal: self.t_goal[j], reward: self.t_reward[j], terminated: self.t_terminated[j] != 0 };
            let (state, next) = (&self.states[s * w..(s + 1) * w], &self.next_states[s * w..(s + 1) * w]);
            b.push(state, self.actions[s], next, self.truncated[s] != 0, label);
        }
        b
    }

    /// The ring slots of the `k` transitions pushed last, oldest first (`k ≤ len()`).
    pub fn last_slots(&self, k: usize) -> Vec<usize> {
        let n = self.len();
        assert!(k <= n, "{k} of {n} transitions");
        if n < self.capacity {
            (n - k..n).collect()
        } else {
            (0..k).map(|i| (self.t_head + self.capacity - k + i) % self.capacity).collect()
        }
    }

    /// Write the buffer to `path` atomically (temporary file + rename).
    pub fn save(&self, path: &Path) -> Result<(), ReplayError> {
        save_atomic(path, |w| {
            w.write_all(MAGIC)?;
            for v in [
                self.capacity,
                self.width,
                self.actions.len(),
                self.step_head,
                self.t_goal.len(),
                self.t_head,
                self.pushed as usize,
            ] {
                w.write_all(&(v as u64).to_le_bytes())?;
            }
            write_f32(w, &self.states)?;
            write_f32(w, &self.next_states)?;
            write_u32(w, &self.actions)?;
            w.write_all(&self.truncated)?;
            write_u32(w, &self.t_step)?;
            write_u32(w, &self.t_goal)?;
            write_f32(w, &self.t_reward)?;
            w.write_all(&self.t_terminated)
        })
    }

    /// Read a buffer written by [`Self::save`].
    pub fn load(path: &Path) -> Result<ReplayBuffer, ReplayError> {
        let p = path.display().to_string();
        let io = |error| ReplayError::Io { path: p.clone(), error };
        let bad = |reason: String| ReplayError::Format { path: p.clone(), reason };
        let f = std::fs::File::open(path).map_err(io)?;
        let file_len = f.metadata().map_err(io)?.len();
        let mut r = std::io::BufReader::with_capacity(1 << 20, f);
        let mut magic = [0u8; 8];
        r.read_exact(&mut magic).map_err(|_| bad("too short for a replay buffer".into()))?;
        if &magic != MAGIC {
            return Err(bad("not a replay buffer (bad magic)".into()));
        }
        let mut h = [0u64; 7];
        for v in &mut h {
            let mut b = [0u8; 8];
            r.read_exact(&mut b).map_err(|_| bad("truncated header".into()))?;
            *v = u64::from_le_bytes(b);
        }
        let [cap, width, steps, step_head, trans, t_head, pushed] = h.map(|v| v as usize);
        let mut buf = ReplayBuffer::new(cap, width).map_err(|e| bad(e.to_string()))?;
        if steps > cap || trans > cap || step_head >= cap.max(1) || t_head >= cap.max(1) {
            return Err(bad(format!("inconsistent header (steps {steps}, transitions {trans}, capacity {cap})")));
        }
        let want = 64 + (steps * width * 2 * 4 + steps * 5 + trans * 13) as u64;
        if file_len != want {
            return Err(bad(format!("size {file_len} bytes, header implies {want}")));
        }
        let rd = |r: &mut std::io::BufReader<std::fs::File>, n: usize| -> Result<Vec<u8>, ReplayError> {
            let mut v = vec![0u8; n];
            r.read_exact(&mut v).map_err(|_| bad("truncated data".into()))?;
            Ok(v)
        };
        buf.states = to_f32(&rd(&mut r, steps * width * 4)?);
        buf.next_states = to_f32(&rd(&mut r, steps * width * 4)?);
        buf.actions = to_u32(&rd(&mut r, steps * 4)?);
        buf.truncated = rd(&mut r, steps)?;
        buf.t_step = to_u32(&rd(&mut r, trans * 4)?);
        buf.t_goal = to_u32(&rd(&mut r, trans * 4)?);
        buf.t_reward = to_f32(&rd(&mut r, trans * 4)?);
        buf.t_terminated = rd(&mut r, trans)?;
        if let Some(&s) = buf.t_step.iter().find(|&&s| s as usize >= steps) {
            return Err(bad(format!("a transition refers to step slot {s}, only {steps} steps held")));
        }
        buf.step_head = step_head;
        buf.t_head = t_head;
        buf.pushed = pushed as u64;
        Ok(buf)
    }
}

/// `size` positions drawn uniformly with replacement from `0..held`: a
/// replay buffer's uniform minibatch (an empty buffer is an error).
pub(crate) fn uniform_picks(held: usize, size: usize, rng: &mut ChaCha8Rng) -> Result<Vec<usize>, ReplayError> {
    if held == 0 {
        return Err(ReplayError::Empty);
    }
    Ok((0..size).map(|_| rng.random_range(0..held)).collect())
}

/// Write a file through `write` into a temporary sibling of `path`, sync it
/// and rename it into place, so a kill never leaves a torn file.
pub(crate) fn save_atomic(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<(), ReplayError> {
    let io = |error| ReplayError::Io { path: path.display().to_string(), error };
    let tmp = tmp_path(path);
    let f = std::fs::File::create(&tmp).map_err(io)?;
    let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
    write(&mut w).map_err(io)?;
    let f = w.into_inner().map_err(|e| io(e.into_error()))?;
    f.sync_all().map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// `path` with `.tmp` appended to its file name (same directory, so the
/// rename is atomic).
pub(crate) fn tmp_path(path: &Path) -> std::path::PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".tmp");
    path.with_file_name(name)
}

fn write_f32(w: &mut impl Write, v: &[f32]) -> std::io::Result<()> {
    let mut bytes = Vec::with_capacity(v.len() * 4);
    v.iter().for_each(|x| bytes.extend_from_slice(&x.to_le_bytes()));
    w.write_all(&bytes)
}
fn write_u32(w: &mut impl Write, v: &[u32]) -> std::io::Result<()> {
    let mut bytes = Vec::with_capacity(v.len() * 4);
    v.iter().for_each(|x| bytes.extend_from_slice(&x.to_le_bytes()));
    w.write_all(&bytes)
}
fn to_f32(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}
fn to_u32(b: &[u8]) -> Vec<u32> {
    b.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn lab(goal: u32) -> Label {
        Label { goal, reward: goal as f32 * 0.5, terminated: goal % 2 == 1 }
    }

    #[test]
    fn ring_evicts_oldest_and_keeps_steps_consistent() {
        let mut b = ReplayBuffer::new(5, 2).unwrap();
        for s in 0..6u32 {
            let x = s as f32;
            b.push_step(&[x, x], s, &[x + 1.0, x], s == 5, &[lab(10 * s), lab(10 * s + 1)]).unwrap();
        }
        assert_eq!(b.len(), 5);
        assert_eq!(b.total_pushed(), 12);
        let held: Vec<u32> = (0..5).map(|i| b.get(i).unwrap().label.goal).collect();
        assert_eq!(held, vec![31, 40, 41, 50, 51]);
        for i in 0..5 {
            let t = b.get(i).unwrap();
            // every transition still sees its own step
            assert_eq!(t.action, t.label.goal / 10);
            assert_eq!(t.state, vec![t.action as f32; 2]);
            assert_eq!(t.truncated, t.action == 5);
            assert_eq!(t.label.terminated, t.label.goal % 2 == 1);
        }
    }

    #[test]
    fn last_slots_name_the_newest_transitions_before_and_after_wrapping() {
        let mut b = ReplayBuffer::new(5, 1).unwrap();
        let push = |b: &mut ReplayBuffer, goals: &[u32]| {
            let labels: Vec<Label> = goals.iter().map(|&g| lab(g)).collect();
            b.push_step(&[0.0], 0, &[0.0], false, &labels).unwrap()
        };
        push(&mut b, &[1, 2, 3]);
        let goals = |b: &ReplayBuffer, k| b.gather(&b.last_slots(k)).goals;
        assert_eq!(goals(&b, 2), vec![2, 3]);
        push(&mut b, &[4, 5]); // now full, head at 0
        assert_eq!(goals(&b, 3), vec![3, 4, 5]);
        push(&mut b, &[6, 7]); // wrapped: slots 0 and 1
        assert_eq!(b.last_slots(2), vec![0, 1]);
        assert_eq!(goals(&b, 4), vec![4, 5, 6, 7]);
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(ReplayBuffer::new(0, 3).is_err());
        let mut b = ReplayBuffer::new(2, 3).unwrap();
        assert!(matches!(b.push_step(&[0.0; 2], 0, &[0.0; 3], false, &[lab(0)]), Err(ReplayError::Width { .. })));
        assert!(matches!(b.push_step(&[0.0; 3], 0, &[0.0; 3], false, &[]), Err(ReplayError::NoLabels)));
        assert!(matches!(
            b.push_step(&[0.0; 3], 0, &[0.0; 3], false, &[lab(0); 3]),
            Err(ReplayError::TooManyLabels { .. })
        ));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        assert!(matches!(b.sample(3, &mut rng), Err(ReplayError::Empty)));
    }

    #[test]
    fn sampling_is_uniform_and_seeded() {
        let mut b = ReplayBuffer::new(100, 1).unwrap();
        for s in 0..4u32 {
            b.push_step(&[s as f32], s, &[0.0], false, &[lab(s)]).unwrap();
        }
        let mut r1 = ChaCha8Rng::seed_from_u64(7);
        let mut r2 = ChaCha8Rng::seed_from_u64(7);
        let a = b.sample(4000, &mut r1).unwrap();
        assert_eq!(a, b.sample(4000, &mut r2).unwrap());
        let mut counts = [0usize; 4];
        for (i, g) in a.goals.iter().enumerate() {
            counts[*g as usize] += 1;
            assert_eq!(a.states[i], *g as f32);
            assert_eq!(a.actions[i], *g);
        }
        assert!(counts.iter().all(|&c| (850..1150).contains(&c)), "{counts:?}");
    }

    #[test]
    fn save_load_round_trip_and_rejects_damage() {
        let dir = std::env::temp_dir().join(format!("hal-replay-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("buf.bin");
        let mut b = ReplayBuffer::new(7, 3).unwrap();
        for s in 0..9u32 {
            let x = s as f32 * 0.25;
            b.push_step(&[x, -x, 1.0], s, &[x, x, 0.5], s % 3 == 0, &[lab(s), lab(s + 100)]).unwrap();
        }
        b.save(&path).unwrap();
        assert!(!tmp_path(&path).exists());
        let c = ReplayBuffer::load(&path).unwrap();
        assert_eq!(b, c);
        let mut r1 = ChaCha8Rng::seed_from_u64(3);
        let mut r2 = ChaCha8Rng::seed_from_u64(3);
        assert_eq!(b.sample(50, &mut r1).unwrap(), c.sample(50, &mut r2).unwrap());
        // a truncated file is refused, with the reason
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
        let e = ReplayBuffer::load(&path).unwrap_err().to_string();
        assert!(e.contains("header implies"), "{e}");
        std::fs::write(&path, b"NOTABUFFER-------").unwrap();
        assert!(ReplayBuffer::load(&path).unwrap_err().to_string().contains("bad magic"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
