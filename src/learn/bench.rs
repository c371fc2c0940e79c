//! Throughput of the learner: double-DQN updates per second at a batch size,
//! for given network widths (the optimisation steps per second
//! at batch 128 and their trade-off against width). Printed by `hal train bench`.
//!
//! The measurement uses random states of the standard setting's shape
//! (5 objects × 13 numbers), random actions/rewards and the goals of the
//! instruction set, so it times exactly the update of training.

use super::ddqn::{Agent, DqnConfig};
use super::encoder::{EncoderKind, GoalTexts};
use super::qnet::NetConfig;
use super::replay::{Label, ReplayBuffer};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// One measured configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct UpdateThroughput {
    /// label of the widths
    pub label: String,
    /// trainable parameters
    pub parameters: i64,
    /// updates per second (median of the timed rounds)
    pub updates_per_s: f64,
    /// greedy action selections per second at batch 1
    pub acts_per_s: f64,
}

/// Times `rounds` rounds of `per_round` updates at `batch`, after one warm-up round.
#[allow(clippy::too_many_arguments)] // a flat list of measurement knobs
pub fn measure(
    label: &str,
    net: &NetConfig,
    encoder: EncoderKind,
    goals: &GoalTexts,
    objects: usize,
    features: usize,
    batch: usize,
    per_round: usize,
    rounds: usize,
) -> Result<UpdateThroughput, super::train::TrainError> {
    tch::manual_seed(0);
    let dqn = DqnConfig { batch_size: batch, ..DqnConfig::default() };
    let mut agent = Agent::new(dqn, |p| super::build_qnet(p, features, net, encoder, goals, None))?;
    let width = objects * features;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut buf = ReplayBuffer::new(4096, width)?;
    for _ in 0..1024 {
        let s: Vec<f32> = (0..width).map(|_| rng.random_range(-0.5..0.5)).collect();
        let s2: Vec<f32> = (0..width).map(|_| rng.random_range(-0.5..0.5)).collect();
        let label = Label {
            goal: rng.random_range(0..goals.len() as u32),
            reward: rng.random_range(0..2) as f32,
            terminated: false,
        };
        buf.push_step(&s, rng.random_range(0..(8 * objects) as u32), &s2, false, &[label])?;
    }
    let mut times = Vec::new();
    for r in 0..=rounds {
        let t = Instant::now();
        for _ in 0..per_round {
            let b = buf.sample(batch, &mut rng)?;
            agent.update(&b, &mut rng);
        }
        if r > 0 {
            times.push(t.elapsed().as_secs_f64());
        }
    }
    times.sort_by(f64::total_cmp);
    let updates_per_s = per_round as f64 / times[times.len() / 2];
    let s: Vec<f32> = (0..width).map(|_| rng.random_range(-0.5..0.5)).collect();
    let t = Instant::now();
    let n = 200;
    for i in 0..n {
        agent.greedy(&s, &[(i % goals.len()) as u32], &mut rng);
    }
    let acts_per_s = n as f64 / t.elapsed().as_secs_f64();
    let parameters = agent.online_vs.trainable_variables().iter().map(|t| t.numel() as i64).sum();
    Ok(UpdateThroughput { label: label.to_string(), parameters, updates_per_s, acts_per_s })
}
