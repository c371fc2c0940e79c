//! Throughput of the learner: double-DQN updates per second at a batch size,
//! for given network widths (the optimisation steps per second
//! at batch 128 and their trade-off against width). Printed by `hal train bench`.
//!
//! The measurement uses random states of the standard setting's shape
//! (5 objects × 13 numbers), random actions/rewards and the goals of the
//! instruction set, so it times exactly the update of training.
//!
//! The image setting ([`measure_image`], `hal train bench --obs image`) adds
//! the two other costs of a training step: a rendered frame, and an
//! environment step with its frame (push, supervisor, render); its updates
//! sample random frames from the pixel replay, bytes turned to numbers as
//! training does. Its figures are medians of [`crate::bench::measure`],
//! by wall clock and by the thread's CPU time.

use super::convnet::{ConvNetConfig, ConvQNet, FRAME_BYTES, GRID_ACTIONS};
use super::ddqn::{Agent, DqnConfig};
use super::encoder::{EncoderKind, GoalTexts};
use super::pixels::{LowReplay, PixelReplay};
use super::qnet::NetConfig;
use super::replay::{Label, ReplayBuffer, StepStore};
use crate::bench::{measure as time, Timing};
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
    device: tch::Device,
) -> Result<UpdateThroughput, super::train::TrainError> {
    tch::manual_seed(0);
    let dqn = DqnConfig { batch_size: batch, ..DqnConfig::default() };
    let mut agent = Agent::new(dqn, |p| super::build_qnet(p, features, net, encoder, goals, None))?;
    agent.to_device(device);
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

/// The image setting's figures ([`measure_image`]).
#[derive(Debug, Clone)]
pub struct ImageThroughput {
    /// one 64 × 64 × 3 frame of five spheres, the reference camera
    pub render: Timing,
    /// one environment step with its frame (kinematic backend, grid action)
    pub env_step: Timing,
    /// per network: its label, trainable parameters, one update, one greedy action at batch 1
    pub networks: Vec<(String, i64, Timing, Timing)>,
}

/// Measures the image setting: rendering, an environment step, and for each
/// of `widths` an update at `batch` and a greedy action on `device`;
/// `seconds` per figure. Every update reads its loss back, so a CUDA update
/// is timed to its end.
pub fn measure_image(
    widths: &[(&str, ConvNetConfig)],
    net: &NetConfig,
    goals: &GoalTexts,
    batch: usize,
    seconds: f64,
    device: tch::Device,
) -> Result<ImageThroughput, super::train::TrainError> {
    use super::env::{make_env, LowConfig, ObsKind, Part, Setup};
    use super::train::GoalEnv;
    use crate::render::{Camera, Image, Renderer};
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let scenes: Vec<_> = (0..64).map(|_| crate::scene::generate::standard(&mut rng)).collect();
    let mut renderer = Renderer::new(Camera::reference(), 64, 64).expect("a valid size");
    let mut image = Image::new(64, 64);
    let render = time(seconds, |i| {
        renderer.render_into(&scenes[i % scenes.len()].objects, None, &mut image).expect("finite positions");
        std::hint::black_box(image.data()[0]);
    });
    let cfg = LowConfig { obs: ObsKind::Image, ..LowConfig::default() };
    let mut env = make_env(&cfg, &Setup::new(&cfg)?, Part::Train)?;
    env.reset(0);
    let mut episode = 0;
    let env_step = time(seconds, |i| {
        let s = env.step((i * 37) % GRID_ACTIONS as usize).expect("a grid action");
        if s.truncated {
            episode += 1;
            env.reset(episode);
        }
    });
    let mut buf = LowReplay::Pixels(PixelReplay::new(4096, 1100 * FRAME_BYTES)?);
    for _ in 0..1024 {
        let frame =
            |rng: &mut ChaCha8Rng| (0..FRAME_BYTES).map(|_| rng.random_range(0..=255u8) as f32).collect::<Vec<_>>();
        let (s, s2) = (frame(&mut rng), frame(&mut rng));
        let label = Label {
            goal: rng.random_range(0..goals.len() as u32),
            reward: rng.random_range(0..2) as f32,
            terminated: false,
        };
        buf.push_step(&s, rng.random_range(0..GRID_ACTIONS as u32), &s2, false, &[label])?;
    }
    let mut networks = Vec::new();
    for (label, conv) in widths {
        tch::manual_seed(0);
        let dqn = DqnConfig { batch_size: batch, ..DqnConfig::default() };
        let mut agent = Agent::new(dqn, |p| {
            ConvQNet::new(&(p / "q"), conv, super::build_encoder(p, net, EncoderKind::Language, goals, None))
        })?;
        agent.to_device(device);
        let batches: Vec<_> = (0..4).map(|_| buf.sample(batch, &mut rng)).collect::<Result<_, _>>()?;
        let update = time(seconds, |i| {
            agent.update(&batches[i % batches.len()], &mut rng);
        });
        let frame = buf.sample(1, &mut rng)?.states;
        let act = time(seconds / 4.0, |i| {
            agent.greedy(&frame, &[(i % goals.len()) as u32], &mut rng);
        });
        let parameters = agent.online_vs.trainable_variables().iter().map(|t| t.numel() as i64).sum();
        networks.push((label.to_string(), parameters, update, act));
    }
    Ok(ImageThroughput { render, env_step, networks })
}
