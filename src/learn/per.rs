//! Prioritized experience replay, proportional variant (Schaul et al. 2016,
//! "Prioritized Experience Replay", §3.3), over the transition slots of a
//! [`ReplayBuffer`].
//!
//! The paper trains both levels from uniformly sampled minibatches (Appendix
//! B); this is an option beside it, for the diverse high-level tasks (App. C) and for
//! experiments (`[replay] prioritized = true`). It is kept beside the buffer
//! rather than inside it, so the uniform buffer stays as small and simple as
//! it is, and its file format unchanged:
//!
//! - a [`SumTree`] holds pᵢ^α for every transition slot; sampling draws one
//!   mass uniformly from each of `size` equal strata of the total and walks
//!   the tree down to the slot that holds it (O(log N) per draw);
//! - a new transition enters with the largest priority seen so far, so it is
//!   replayed at least once soon;
//! - after an update, pᵢ = |δᵢ| + ε from the transition's TD error;
//! - importance weights wᵢ = (N·P(i))^(−β) / maxⱼ wⱼ (max over the
//!   minibatch) correct the bias; β is annealed from `beta_start` to
//!   `beta_end` over the run.
//!
//! ```
//! use hal::learn::per::SumTree;
//! let mut t = SumTree::new(4);
//! t.set(0, 1.0);
//! t.set(2, 3.0);
//! assert_eq!(t.total(), 4.0);
//! assert_eq!(t.find(0.5), 0);
//! assert_eq!(t.find(1.5), 2);
//! ```

use super::replay::{ReplayBuffer, ReplayError};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::path::Path;

/// Prioritized replay settings (`[replay]` in a training config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerConfig {
    /// Sample proportionally to TD error instead of uniformly (paper: uniform, false).
    pub prioritized: bool,
    /// Priority exponent α (Schaul et al.: 0.6); 0 is uniform.
    pub alpha: f64,
    /// Importance-sampling exponent β at the first learning cycle (Schaul et al.: 0.4).
    pub beta_start: f64,
    /// β at the last cycle, reached linearly (Schaul et al.: 1).
    pub beta_end: f64,
    /// Added to |δ| so that no transition has zero priority. Q units.
    pub eps: f64,
}

impl Default for PerConfig {
    fn default() -> PerConfig {
        PerConfig { prioritized: false, alpha: 0.6, beta_start: 0.4, beta_end: 1.0, eps: 1e-3 }
    }
}

impl PerConfig {
    /// Checks the ranges; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        if !(0.0..=1.0).contains(&self.alpha) {
            return Err(format!("replay.alpha = {} must be in [0, 1]", self.alpha));
        }
        for (name, b) in [("beta_start", self.beta_start), ("beta_end", self.beta_end)] {
            if !(0.0..=1.0).contains(&b) {
                return Err(format!("replay.{name} = {b} must be in [0, 1]"));
            }
        }
        if !(self.eps > 0.0 && self.eps.is_finite()) {
            return Err(format!("replay.eps = {} must be positive", self.eps));
        }
        Ok(())
    }

    /// β after `progress` ∈ [0, 1] of the run.
    pub fn beta(&self, progress: f64) -> f64 {
        self.beta_start + (self.beta_end - self.beta_start) * progress.clamp(0.0, 1.0)
    }
}

/// A binary tree of sums over `capacity` non-negative leaves.
#[derive(Debug, Clone, PartialEq)]
pub struct SumTree {
    leaves: usize,
    /// node 1 is the root; the leaves are nodes `leaves .. 2·leaves`
    nodes: Vec<f64>,
    capacity: usize,
}

impl SumTree {
    /// A tree of `capacity` zero leaves.
    pub fn new(capacity: usize) -> SumTree {
        let leaves = capacity.max(1).next_power_of_two();
        SumTree { leaves, nodes: vec![0.0; 2 * leaves], capacity }
    }

    /// Number of leaves.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Sets leaf `i` to `value` (≥ 0) and updates the sums above it.
    pub fn set(&mut self, i: usize, value: f64) {
        assert!(i < self.capacity, "leaf {i} of {}", self.capacity);
        debug_assert!(value >= 0.0 && value.is_finite());
        let mut n = self.leaves + i;
        self.nodes[n] = value;
        while n > 1 {
            n /= 2;
            self.nodes[n] = self.nodes[2 * n] + self.nodes[2 * n + 1];
        }
    }

    /// Leaf `i`.
    pub fn get(&self, i: usize) -> f64 {
        self.nodes[self.leaves + i]
    }

    /// The sum of all leaves.
    pub fn total(&self) -> f64 {
        self.nodes[1]
    }

    /// The leaf where the running sum passes `mass` (0 ≤ mass < total):
    /// leaf i is found for mass in [Σ_{j<i} vⱼ, Σ_{j≤i} vⱼ).
    pub fn find(&self, mut mass: f64) -> usize {
        let mut n = 1;
        while n < self.leaves {
            let left = self.nodes[2 * n];
            if mass < left || self.nodes[2 * n + 1] <= 0.0 {
                n *= 2;
            } else {
                mass -= left;
                n = 2 * n + 1;
            }
        }
        // rounding can step onto a zero leaf at the right edge; walk back to a live one
        let mut i = (n - self.leaves).min(self.capacity - 1);
        while self.get(i) <= 0.0 && i > 0 {
            i -= 1;
        }
        i
    }
}

/// Priorities of the transition slots of one replay buffer.
#[derive(Debug, Clone, PartialEq)]
pub struct Priorities {
    tree: SumTree,
    alpha: f64,
    eps: f64,
    /// the largest |δ| + ε seen (before the exponent)
    max_priority: f64,
}

const MAGIC: &[u8; 8] = b"HALPRIO1";

impl Priorities {
    /// Priorities for a buffer of `capacity` transitions.
    pub fn new(capacity: usize, cfg: &PerConfig) -> Priorities {
        Priorities { tree: SumTree::new(capacity), alpha: cfg.alpha, eps: cfg.eps, max_priority: 1.0 }
    }

    /// The priority exponent.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// Gives `slots` (just written) the largest priority so far.
    pub fn on_push(&mut self, slots: &[usize]) {
        let p = self.max_priority.powf(self.alpha);
        for &s in slots {
            self.tree.set(s, p);
        }
    }

    /// `size` slots drawn proportionally to priority (stratified), with their
    /// importance weights for exponent `beta`, normalised to a maximum of 1.
    pub fn sample(
        &self,
        buffer: &ReplayBuffer,
        size: usize,
        beta: f64,
        rng: &mut ChaCha8Rng,
    ) -> Result<(Vec<usize>, Vec<f32>), ReplayError> {
        let total = self.tree.total();
        if buffer.is_empty() || total <= 0.0 || size == 0 {
            return Err(ReplayError::Empty);
        }
        let n = buffer.len() as f64;
        let seg = total / size as f64;
        let slots: Vec<usize> =
            (0..size).map(|k| self.tree.find((k as f64 + rng.random::<f64>()) * seg).min(buffer.len() - 1)).collect();
        let raw: Vec<f64> = slots.iter().map(|&s| (n * self.tree.get(s) / total).powf(-beta)).collect();
        let max = raw.iter().copied().fold(f64::MIN_POSITIVE, f64::max);
        Ok((slots, raw.iter().map(|w| (w / max) as f32).collect()))
    }

    /// Sets the priorities of `slots` from their TD errors.
    pub fn update(&mut self, slots: &[usize], td_abs: &[f32]) {
        for (&s, &d) in slots.iter().zip(td_abs) {
            let p = f64::from(d).abs() + self.eps;
            self.max_priority = self.max_priority.max(p);
            self.tree.set(s, p.powf(self.alpha));
        }
    }

    /// The sampling weight pᵢ^α of slot `i`.
    pub fn weight(&self, i: usize) -> f64 {
        self.tree.get(i)
    }

    /// Writes the priorities to `path` atomically.
    pub fn save(&self, path: &Path) -> Result<(), ReplayError> {
        let io = |error| ReplayError::Io { path: path.display().to_string(), error };
        let tmp = super::replay::tmp_path(path);
        {
            let mut w = std::io::BufWriter::new(std::fs::File::create(&tmp).map_err(io)?);
            w.write_all(MAGIC).map_err(io)?;
            w.write_all(&(self.tree.capacity as u64).to_le_bytes()).map_err(io)?;
            for v in [self.alpha, self.eps, self.max_priority] {
                w.write_all(&v.to_le_bytes()).map_err(io)?;
            }
            let mut bytes = Vec::with_capacity(8 * self.tree.capacity);
            (0..self.tree.capacity).for_each(|i| bytes.extend_from_slice(&self.tree.get(i).to_le_bytes()));
            w.write_all(&bytes).map_err(io)?;
            w.into_inner().map_err(|e| io(e.into_error()))?.sync_all().map_err(io)?;
        }
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// Reads what [`Self::save`] wrote.
    pub fn load(path: &Path) -> Result<Priorities, ReplayError> {
        let p = path.display().to_string();
        let bad = |reason: &str| ReplayError::Format { path: p.clone(), reason: reason.into() };
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .and_then(|mut f| f.read_to_end(&mut bytes))
            .map_err(|error| ReplayError::Io { path: p.clone(), error })?;
        if bytes.len() < 40 || &bytes[..8] != MAGIC {
            return Err(bad("not a priorities file (bad magic or too short)"));
        }
        let u = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
        let f = |i: usize| f64::from_bits(u(i));
        let cap = u(8) as usize;
        if bytes.len() != 40 + 8 * cap {
            return Err(bad(&format!("size {} bytes, header implies {}", bytes.len(), 40 + 8 * cap)));
        }
        let mut tree = SumTree::new(cap);
        for i in 0..cap {
            let v = f(40 + 8 * i);
            if !(v >= 0.0 && v.is_finite()) {
                return Err(bad(&format!("priority {v} of slot {i} is not a non-negative number")));
            }
            tree.set(i, v);
        }
        Ok(Priorities { tree, alpha: f(16), eps: f(24), max_priority: f(32) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::replay::Label;
    use rand::SeedableRng;

    #[test]
    fn the_tree_sums_and_finds() {
        let mut t = SumTree::new(5);
        for (i, v) in [1.0, 0.0, 2.0, 3.0, 4.0].into_iter().enumerate() {
            t.set(i, v);
        }
        assert_eq!(t.total(), 10.0);
        let found: Vec<usize> = [0.0, 0.99, 1.0, 2.99, 3.0, 5.99, 6.0, 9.99].iter().map(|&m| t.find(m)).collect();
        assert_eq!(found, vec![0, 0, 2, 2, 3, 3, 4, 4]);
        t.set(4, 0.0);
        assert_eq!(t.total(), 6.0);
        assert_eq!(t.find(5.999_999_999), 3, "never a zero leaf");
    }

    fn buffer(n: u32) -> ReplayBuffer {
        let mut b = ReplayBuffer::new(100, 1).unwrap();
        for g in 0..n {
            b.push_step(&[g as f32], 0, &[0.0], false, &[Label { goal: g, reward: 0.0, terminated: false }]).unwrap();
        }
        b
    }

    #[test]
    fn sampling_follows_the_priorities_and_weights_undo_it() {
        let buf = buffer(4);
        let cfg = PerConfig { alpha: 1.0, ..PerConfig::default() };
        let mut pr = Priorities::new(buf.capacity(), &cfg);
        pr.on_push(&[0, 1, 2, 3]);
        // TD errors 0, 1, 2, 5 (+ ε) → sampling weights ∝ 0.001, 1.001, 2.001, 5.001
        pr.update(&[0, 1, 2, 3], &[0.0, 1.0, 2.0, 5.0]);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut counts = [0usize; 4];
        for _ in 0..500 {
            let (slots, w) = pr.sample(&buf, 16, 1.0, &mut rng).unwrap();
            slots.iter().for_each(|&s| counts[s] += 1);
            assert!(w.iter().all(|&x| x > 0.0 && x <= 1.0));
        }
        let total: f64 = 8.004;
        for (s, want) in [(1, 1.001), (2, 2.001), (3, 5.001)] {
            let got = counts[s] as f64 / 8000.0;
            assert!((got - want / total).abs() < 0.02, "slot {s}: {got} vs {}", want / total);
        }
        assert!(counts[0] < 20, "{counts:?}");
        // β = 1: w ∝ 1/P, the rarest slot of a batch has weight 1
        let (slots, w) = pr.sample(&buf, 64, 1.0, &mut rng).unwrap();
        let i1 = slots.iter().position(|&s| s == 1).unwrap();
        let i3 = slots.iter().position(|&s| s == 3).unwrap();
        assert!((w[i1] / w[i3] - 5.001 / 1.001).abs() < 1e-3, "{} {}", w[i1], w[i3]);
    }

    #[test]
    fn new_transitions_get_the_largest_priority() {
        let buf = buffer(3);
        let mut pr = Priorities::new(buf.capacity(), &PerConfig::default());
        pr.on_push(&[0, 1]);
        pr.update(&[0, 1], &[3.0, 0.5]);
        pr.on_push(&[2]);
        assert_eq!(pr.weight(2), pr.weight(0));
        assert!(pr.weight(1) < pr.weight(0));
    }

    #[test]
    fn save_load_round_trip_and_damage() {
        let dir = std::env::temp_dir().join(format!("hal-per-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut pr = Priorities::new(10, &PerConfig::default());
        pr.on_push(&[0, 1, 2]);
        pr.update(&[1], &[4.0]);
        let p = dir.join("p.bin");
        pr.save(&p).unwrap();
        assert_eq!(Priorities::load(&p).unwrap(), pr);
        let mut bytes = std::fs::read(&p).unwrap();
        bytes.truncate(50);
        std::fs::write(&p, &bytes).unwrap();
        let e = Priorities::load(&p).unwrap_err().to_string();
        assert!(e.contains("p.bin") && e.contains("header implies"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn config_ranges_are_checked() {
        assert!(PerConfig::default().validate().is_ok());
        let e = PerConfig { alpha: 1.5, ..PerConfig::default() }.validate().unwrap_err();
        assert!(e.contains("replay.alpha"), "{e}");
        let e = PerConfig { eps: 0.0, ..PerConfig::default() }.validate().unwrap_err();
        assert!(e.contains("replay.eps"), "{e}");
        assert_eq!(PerConfig::default().beta(0.5), 0.7);
    }
}
