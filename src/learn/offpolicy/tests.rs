use super::*;
use crate::env::high::{FlatEnv, HighLevelConfig, HighLevelEnv, InstructionMask, OraclePolicy};
use crate::family::Family;
use crate::task::Task;
use hal_kinematic::{KinematicBackend, KinematicConfig};
use rand::SeedableRng;

fn kinematic() -> KinematicBackend {
    KinematicBackend::new(KinematicConfig::default())
}

/// One constraint that one instruction of I achieves: the agent must learn to name it.
fn one_instruction_env() -> HighLevelEnv<KinematicBackend, OraclePolicy> {
    let text = "task blue_left\nreset until at most 0 hold\nconstraint \"There is a red ball; are there any blue balls left of it?\"\n";
    let task = Task::parse("blue_left.task", text).unwrap();
    let set = Family::shipped("clevr_standard").unwrap().instructions().unwrap();
    // T′ = 3 with early stopping keeps the scripted oracle's lookahead cheap
    let cfg =
        HighLevelConfig { max_steps: 10, steps_per_instruction: 3, stop_early: true, ..HighLevelConfig::default() };
    HighLevelEnv::new(kinematic(), set, task, OraclePolicy::default(), cfg).unwrap()
}

fn small_dqn() -> TaskDqnConfig {
    TaskDqnConfig {
        lr: 1e-3,
        batch_size: 64,
        hidden: vec![64, 64],
        target_every: 50,
        eps_fraction: 0.3,
        ..TaskDqnConfig::default()
    }
}

fn schedule(total_steps: u64) -> TaskSchedule {
    TaskSchedule {
        total_steps,
        learning_starts: 5,
        buffer_capacity: 10_000,
        log_every: 5,
        checkpoint_every: 5,
        eval_every: 0,
        eval_episodes: 0,
        ..TaskSchedule::default()
    }
}

fn learner<E: TaskEnv>(env: &E, seed: i64) -> DqnLearner<Mlp> {
    tch::manual_seed(seed);
    let (w, n) = (env.state_width() as i64, env.num_actions() as i64);
    DqnLearner::new(small_dqn(), (-10.0, 0.0), |p| Mlp::new(&(p / "q"), w, &[64, 64], n)).unwrap()
}

#[test]
fn the_target_clip_follows_the_task_rewards() {
    let env = one_instruction_env();
    let l = learner(&env, 0);
    let (lo, hi) = l.clip();
    assert!((lo + 100.0).abs() < 1e-9 && hi == 0.0, "{lo} {hi}");
    // a tighter bound replaces it; an empty one is refused
    assert_eq!(learner(&env, 0).with_clip((-1.0, 0.0)).unwrap().clip(), (-1.0, 0.0));
    let e = learner(&env, 0).with_clip((0.0, 0.0)).unwrap_err().to_string();
    assert!(e.contains("target clip [0, 0] is empty"), "{e}");
}

#[test]
fn epsilon_falls_linearly_over_the_first_fraction() {
    let c = TaskDqnConfig::default();
    assert_eq!(c.epsilon(0, 2_000_000), 1.0);
    assert!((c.epsilon(150_000, 2_000_000) - 0.525).abs() < 1e-12);
    assert!((c.epsilon(300_000, 2_000_000) - 0.05).abs() < 1e-12);
    assert!((c.epsilon(1_999_999, 2_000_000) - 0.05).abs() < 1e-12);
}

#[test]
fn the_learning_rate_follows_its_schedule_from_the_first_update_and_after_a_resume() {
    let c = TaskDqnConfig { lr: 1e-3, lr_schedule: vec![(100, 2e-4), (300, 5e-5)], ..TaskDqnConfig::default() };
    assert_eq!(
        (c.lr_at(0), c.lr_at(99), c.lr_at(100), c.lr_at(299), c.lr_at(300), c.lr_at(10_000)),
        (1e-3, 1e-3, 2e-4, 2e-4, 5e-5, 5e-5)
    );
    assert_eq!(TaskDqnConfig::default().lr_at(1_000_000), TaskDqnConfig::default().lr, "no schedule: lr throughout");
    let bad = TaskDqnConfig { lr_schedule: vec![(100, 2e-4), (100, 1e-4)], ..TaskDqnConfig::default() };
    assert!(bad.validate().unwrap_err().contains("dqn.lr_schedule[1] = [100, 0.0001]: steps must increase"));
    let bad = TaskDqnConfig { lr_schedule: vec![(5, 0.0)], ..TaskDqnConfig::default() };
    assert!(bad.validate().unwrap_err().contains("the learning rate must be positive"));
    let t: TaskDqnConfig = toml::from_str("lr = 1e-3\nlr_schedule = [[100, 2e-4]]").unwrap();
    assert_eq!(t.lr_schedule, vec![(100, 2e-4)]);

    let dir = std::env::temp_dir().join(format!("hal-task-lr-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let make = || {
        let env = one_instruction_env();
        tch::manual_seed(3);
        let (w, n) = (env.state_width() as i64, env.num_actions() as i64);
        let cfg = TaskDqnConfig { lr_schedule: vec![(40, 1e-4)], ..small_dqn() };
        let l = DqnLearner::new(cfg, (-10.0, 0.0), |p| Mlp::new(&(p / "q"), w, &[64, 64], n)).unwrap();
        TaskTrainer::new(env, l, schedule(200), &PerConfig::default(), 3).unwrap()
    };
    let mut a = make();
    assert_eq!(a.learner.lr(), 1e-3, "lr before any update");
    while a.state.steps < 40 {
        a.run_row(|_| {}).unwrap();
    }
    a.save_checkpoint(&dir).unwrap();
    let m = a.run_row(|_| {}).unwrap();
    assert!(m.updates > 0);
    assert_eq!(a.learner.lr(), 1e-4, "from step 40 on");
    // resumed: the first update past step 40 uses the scheduled rate too, bit for bit
    let mut b = make();
    b.load_checkpoint(&dir).unwrap();
    let mb = b.run_row(|_| {}).unwrap();
    assert_eq!(b.learner.lr(), 1e-4);
    assert_eq!(m.loss.to_bits(), mb.loss.to_bits());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A tiny end-to-end training of the high level over the scripted oracle:
/// it learns to name the one instruction that solves the task.
#[test]
fn the_high_level_learns_to_name_the_instruction_that_solves_its_task() {
    let env = one_instruction_env();
    let l = learner(&env, 1);
    let mut t = TaskTrainer::new(env, l, schedule(800), &PerConfig::default(), 1).unwrap();
    let mut rows = Vec::new();
    while !t.finished() {
        rows.push(t.run_row(|_| {}).unwrap());
    }
    let losses: Vec<f64> = rows.iter().map(|m| m.loss).collect();
    assert!(rows.iter().skip(3).all(|m| m.loss.is_finite()), "{losses:?}");
    assert_eq!(rows[0].updates, 0, "no updates before learning_starts");
    let greedy = evaluate(&mut one_instruction_env(), &t.learner, 20, 0.0, 77).unwrap();
    let random = evaluate_random(&mut one_instruction_env(), 20, 77).unwrap();
    let ((gs, gr), (rs, rr)) = (summarize(&greedy), summarize(&random));
    assert!(gs >= 0.9, "greedy success {gs}");
    assert!(gr > rr + 20.0, "greedy return {gr} vs random {rr} (random success {rs})");
}

#[test]
fn a_resumed_task_run_continues_bit_for_bit() {
    let dir = std::env::temp_dir().join(format!("hal-task-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let task = || Task::shipped("object_ordering").unwrap().clone();
    let make = || {
        let env = FlatEnv::new(kinematic(), task(), 30).unwrap();
        let l = learner(&env, 4);
        TaskTrainer::new(env, l, schedule(100_000), &PerConfig { prioritized: true, ..PerConfig::default() }, 4)
            .unwrap()
    };
    let mut a = make();
    for _ in 0..3 {
        let m = a.run_row(|_| {}).unwrap();
        append_task_metrics(&dir.join("metrics.csv"), &m).unwrap();
    }
    a.save_checkpoint(&dir).unwrap();
    let ma = a.run_row(|_| {}).unwrap();
    append_task_metrics(&dir.join("metrics.csv"), &ma).unwrap();
    let mut b = make();
    b.load_checkpoint(&dir).unwrap();
    truncate_task_metrics(&dir.join("metrics.csv"), b.state.rows).unwrap();
    assert_eq!(std::fs::read_to_string(dir.join("metrics.csv")).unwrap().lines().count(), 4);
    let mb = b.run_row(|_| {}).unwrap();
    assert_eq!((ma.steps, ma.updates, ma.episodes), (mb.steps, mb.updates, mb.episodes));
    assert!(ma.updates > 0);
    assert_eq!(ma.loss.to_bits(), mb.loss.to_bits(), "the same updates, bit for bit");
    assert_eq!(ma.ret.to_bits(), mb.ret.to_bits());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn masked_actions_are_never_chosen() {
    let q = [3.0f32, 9.0, -1.0, 9.0, 5.0];
    assert_eq!(masked_argmax(&q, &[true; 5]), 1, "the first of equal maxima");
    assert_eq!(masked_argmax(&q, &[true, false, true, false, true]), 4);
    assert_eq!(masked_argmax(&q, &[false; 5]), 0);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mask = [false, true, false, false, true];
    let mut seen = [0; 5];
    for _ in 0..400 {
        seen[random_action(5, Some(&mask), &mut rng)] += 1;
    }
    assert_eq!((seen[0], seen[2], seen[3]), (0, 0, 0));
    assert!(seen[1] > 150 && seen[4] > 150, "{seen:?}");
    // without a mask (or with one that allows nothing) it draws as random_range(0..n)
    let (mut a, mut b) = (ChaCha8Rng::seed_from_u64(5), ChaCha8Rng::seed_from_u64(5));
    for _ in 0..20 {
        assert_eq!(random_action(7, None, &mut a), b.random_range(0..7));
        assert_eq!(random_action(7, Some(&[false; 7]), &mut a), b.random_range(0..7));
    }
    // the learner's greedy and ε-greedy choices keep to the mask
    let env = one_instruction_env();
    let l = learner(&env, 3);
    let s = vec![0.1f32; env.state_width()];
    let free = l.greedy(&s, None);
    let mut m = vec![true; env.num_actions()];
    m[free] = false;
    let masked = l.greedy(&s, Some(&m));
    assert_ne!(masked, free);
    for eps in [0.0, 0.5, 1.0] {
        for _ in 0..50 {
            assert!(m[l.act(&s, m.len(), Some(&m), eps, &mut rng)]);
        }
    }
}

/// The double-DQN target's argmax at s′ ranges over the actions s′ offered.
#[test]
fn the_target_argmax_keeps_to_the_next_states_mask() {
    let env = one_instruction_env();
    let (w, n) = (env.state_width(), env.num_actions());
    let b = super::super::replay::Batch {
        states: vec![0.2; w],
        next_states: vec![0.3; w],
        actions: vec![0],
        goals: vec![0],
        rewards: vec![-10.0],
        terminated: vec![0.0],
        truncated: vec![0.0],
    };
    // the target that each mask implies, from the same networks
    let target = |mask: Option<&[bool]>| {
        let mut l = learner(&env, 6);
        let q_next = l.q_values(&b.next_states, 1);
        let on = Vec::<f32>::try_from(q_next.view([-1])).unwrap();
        let tg = Vec::<f32>::try_from(
            tch::no_grad(|| l.target.forward(&Tensor::from_slice(&b.next_states).view([1, -1]))).view([-1]),
        )
        .unwrap();
        let a = mask.map_or_else(|| masked_argmax(&on, &vec![true; n]), |m| masked_argmax(&on, m));
        let q0 = Vec::<f32>::try_from(l.q_values(&b.states, 1).view([-1])).unwrap()[0];
        let (u, _) = l.update(&b, None, mask);
        // one tuple: the loss is the Huber of (q0 − y); recover |q0 − y| (beyond δ = 1: loss + 0.5)
        let expected_y = (-10.0 + 0.9 * tg[a]).clamp(-100.0, 0.0);
        let d = (f64::from(q0) - f64::from(expected_y)).abs();
        let huber = if d <= 1.0 { 0.5 * d * d } else { d - 0.5 };
        (a, huber, u.loss)
    };
    let (free, h, loss) = target(None);
    assert!((h - loss).abs() < 1e-4, "{h} {loss}");
    let mut m = vec![true; n];
    m[free] = false;
    let (masked, h, loss) = target(Some(&m));
    assert_ne!(masked, free);
    assert!((h - loss).abs() < 1e-4, "the masked target: {h} {loss}");
}

/// A stateless low level (a resumed run restarts a policy's own random
/// numbers, so the bit-for-bit check needs one without): the push a goal's
/// index names.
struct PushByGoal;

impl crate::env::high::LowPolicy<KinematicBackend> for PushByGoal {
    fn act(&mut self, env: &mut crate::env::LowLevelEnv<KinematicBackend>) -> Result<usize, crate::env::EnvError> {
        Ok(env.goal().unwrap_or(0) * 7 % env.num_actions())
    }
    fn name(&self) -> String {
        "push by goal".into()
    }
}

/// A run over the open instructions keeps its masks in the checkpoint and
/// resumes bit for bit; a checkpoint without them is refused by name.
#[test]
fn a_resumed_masked_run_continues_bit_for_bit() {
    let dir = std::env::temp_dir().join(format!("hal-task-mask-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let make = |mask: InstructionMask| {
        let task = Task::shipped("object_sorting").unwrap().clone();
        let set = Family::shipped("clevr_standard").unwrap().instructions().unwrap();
        let cfg = HighLevelConfig { max_steps: 8, steps_per_instruction: 2, mask, ..HighLevelConfig::default() };
        let env = HighLevelEnv::new(kinematic(), set, task, PushByGoal, cfg).unwrap();
        let l = learner(&env, 8);
        TaskTrainer::new(env, l, TaskSchedule { learning_starts: 2, ..schedule(100_000) }, &PerConfig::default(), 8)
            .unwrap()
    };
    let mut a = make(InstructionMask::Open);
    assert!(a.masks.is_some());
    for _ in 0..3 {
        a.run_row(|_| {}).unwrap();
    }
    a.save_checkpoint(&dir).unwrap();
    assert!(dir.join("checkpoint/masks.bin").exists());
    let saved = a.masks.clone();
    let ma = a.run_row(|_| {}).unwrap();
    let mut b = make(InstructionMask::Open);
    b.load_checkpoint(&dir).unwrap();
    assert_eq!(b.masks, saved, "the masks as they were saved");
    let mb = b.run_row(|_| {}).unwrap();
    assert!(ma.updates > 0);
    assert_eq!(ma.loss.to_bits(), mb.loss.to_bits(), "the same updates, bit for bit");
    assert_eq!(ma.ret.to_bits(), mb.ret.to_bits());
    // an unmasked run's checkpoint has no masks for a masked run to resume from
    let mut c = make(InstructionMask::All);
    c.run_row(|_| {}).unwrap();
    let plain = dir.join("plain");
    std::fs::create_dir_all(&plain).unwrap();
    c.save_checkpoint(&plain).unwrap();
    let e = make(InstructionMask::Open).load_checkpoint(&plain).unwrap_err().to_string();
    assert!(e.contains("masks.bin") || e.contains("action masks"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_better_check_beats_the_best_by_success_then_return() {
    let c = |success_rate, ret| BestCheck { row: 4, steps: 500, low_steps: 2500, success_rate, ret };
    assert!(c(0.1, -900.0).beats(None), "the first check is the best so far");
    assert!(c(0.5, -900.0).beats(Some(&c(0.4, -100.0))), "success first");
    assert!(c(0.5, -100.0).beats(Some(&c(0.5, -200.0))), "then return");
    assert!(!c(0.5, -200.0).beats(Some(&c(0.5, -200.0))), "a tie keeps the earlier one");
    assert!(!c(0.3, 0.0).beats(Some(&c(0.5, -990.0))));
    let d = tempfile::tempdir().unwrap();
    let best = d.path().join("best");
    std::fs::create_dir_all(&best).unwrap();
    assert_eq!(BestCheck::read(d.path()), None);
    c(0.5, -120.5).write(&best).unwrap();
    assert_eq!(BestCheck::read(d.path()), Some(c(0.5, -120.5)));
}

#[test]
fn the_grounding_is_read_from_toml_and_belongs_to_the_grounded_network() {
    use super::super::grounded::Grounding;
    let t: TaskDqnConfig = toml::from_str("net = \"grounded\"\ngrounding = \"attributes\"").unwrap();
    assert_eq!((t.net, t.grounding), (QNet::Grounded, Grounding::Attributes));
    assert!(t.validate().is_ok());
    let old: TaskDqnConfig = toml::from_str("net = \"grounded\"").unwrap();
    assert_eq!(old.grounding, Grounding::Positions, "a config without the key keeps its meaning");
    let mlp = TaskDqnConfig { grounding: Grounding::Attributes, ..TaskDqnConfig::default() };
    assert!(mlp.validate().unwrap_err().contains("dqn.net = \"grounded\""));
    let e = toml::from_str::<TaskDqnConfig>("grounding = \"shapes\"").unwrap_err().to_string();
    assert!(e.contains("shapes") && e.contains("attributes"), "{e}");
}

/// `q_start = "floor"` adds r_min/(1 − γ) to every Q-value: the same
/// network's actions stay the same, and the update's target and loss see the
/// offset on both sides.
#[test]
fn a_floor_start_offsets_the_values_and_not_the_actions() {
    let env = one_instruction_env();
    let (w, n) = (env.state_width(), env.num_actions());
    let make = |q_start| {
        let cfg = TaskDqnConfig { q_start, ..small_dqn() };
        DqnLearner::new(cfg, (-10.0, 0.0), |p| Mlp::new(&(p / "q"), w as i64, &[64, 64], n as i64)).unwrap()
    };
    let (mut zero, mut floor) = (make(QStart::Zero), make(QStart::Floor));
    // the same weights (the tests share libtorch's generator, so seeding does not promise them)
    floor.online_vs.copy(&zero.online_vs).unwrap();
    floor.target_vs.copy(&zero.target_vs).unwrap();
    assert!(zero.q_offset() == 0.0 && (floor.q_offset() + 100.0).abs() < 1e-9, "{}", floor.q_offset());
    let s = vec![0.25; w];
    let qz = Vec::<f32>::try_from(zero.q_values(&s, 1).view([-1])).unwrap();
    let qf = Vec::<f32>::try_from(floor.q_values(&s, 1).view([-1])).unwrap();
    for (a, b) in qz.iter().zip(&qf) {
        assert!((b - a + 100.0).abs() < 1e-3, "{a} {b}");
    }
    assert_eq!(zero.greedy(&s, None), floor.greedy(&s, None));
    // one tuple: y = −10 + 0.9·Q_target(s′, a*) with Q = f + b; the loss is Huber(q − y)
    let b = super::super::replay::Batch {
        states: s.clone(),
        next_states: vec![0.5; w],
        actions: vec![2],
        goals: vec![0],
        rewards: vec![-10.0],
        terminated: vec![0.0],
        truncated: vec![0.0],
    };
    let huber = |d: f64| if d.abs() <= 1.0 { 0.5 * d * d } else { d.abs() - 0.5 };
    let expected = |l: &DqnLearner<Mlp>| {
        let next = Vec::<f32>::try_from(l.q_values(&b.next_states, 1).view([-1])).unwrap();
        let a = masked_argmax(&next, &vec![true; n]);
        let tg = tch::no_grad(|| l.target.forward(&Tensor::from_slice(&b.next_states).view([1, -1])));
        let tg = f64::from(Vec::<f32>::try_from(tg.view([-1])).unwrap()[a]) + l.q_offset();
        let q = f64::from(Vec::<f32>::try_from(l.q_values(&b.states, 1).view([-1])).unwrap()[2]);
        huber(q - (-10.0 + 0.9 * tg).clamp(-100.0, 0.0))
    };
    let (hz, hf) = (expected(&zero), expected(&floor));
    let (uz, uf) = (zero.update(&b, None, None).0, floor.update(&b, None, None).0);
    assert!((uz.loss - hz).abs() < 1e-3 && (uf.loss - hf).abs() < 1e-3, "{uz:?} {hz} {uf:?} {hf}");
    assert!(uf.q_mean < -90.0 && uz.q_mean > -10.0, "q_mean is in the task's units: {uz:?} {uf:?}");
    // a fresh network's f is near 0: the zero start is about 10 from its target (−10 + 0.9·f′),
    // the floor start about f − 0.9·f′ from its own (−100 + 0.9·f′)
    assert!(hz > 5.0 && hf < 2.0, "{hz} {hf}");
    let t: TaskDqnConfig = toml::from_str("q_start = \"floor\"").unwrap();
    assert_eq!(t.q_start, QStart::Floor);
    let e = toml::from_str::<TaskDqnConfig>("q_start = \"one\"").unwrap_err().to_string();
    assert!(e.contains("one") && e.contains("floor"), "{e}");
}

/// A scripted task: the state is the step count; episode seeds that are even
/// succeed at their 4th step, odd ones end at the step limit of 6. The
/// reward of step t (from 1) is −t, and 0 at the success. Of its 4
/// constraint parts, min(t, 4) hold (min(t, 3) in an episode that fails).
struct Chain {
    t: usize,
    succeeds: bool,
}

impl Chain {
    fn check(&self) -> crate::task::Check {
        let k = self.t.min(if self.succeeds { 4 } else { 3 });
        crate::task::Check { parts: vec![(0..4).map(|i| i < k).collect()] }
    }
}

impl TaskEnv for Chain {
    fn num_actions(&self) -> usize {
        2
    }
    fn state_width(&self) -> usize {
        1
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, crate::env::EnvError> {
        (self.t, self.succeeds) = (0, seed.is_multiple_of(2));
        Ok(vec![0.0])
    }
    fn step(&mut self, _action: usize) -> Result<TaskStep, crate::env::EnvError> {
        self.t += 1;
        let success = self.succeeds && self.t == 4;
        Ok(TaskStep {
            state: vec![self.t as f32],
            reward: if success { 0.0 } else { -(self.t as f32) },
            terminated: success,
            truncated: !success && self.t == 6,
            success,
            check: self.check(),
            low_steps: 1,
            pushes: Vec::new(),
            instruction_holds: None,
        })
    }
    fn action_mask(&self) -> Option<&[bool]> {
        None
    }
    fn progress(&self) -> Option<f64> {
        crate::env::high::progress_of(&self.check())
    }
}

/// One episode of [`Chain`] (succeeding for an even `episode_seed`) with
/// `cfg` at γ 0.5, and its stored transitions: (state, reward, next state,
/// terminal), with the episode's return as the metrics count it.
fn chain_episode(cfg: TaskDqnConfig, episode_seed: u64) -> (Vec<(f32, f32, f32, bool)>, f64) {
    let cfg = TaskDqnConfig { gamma: 0.5, ..cfg };
    let learner = DqnLearner::new(cfg, (-10.0, 0.0), |p| Mlp::new(&(p / "q"), 1, &[8], 2)).unwrap();
    let mut sched = schedule(1000);
    sched.learning_starts = 1000;
    sched.log_every = 1;
    let mut t = TaskTrainer::new(Chain { t: 0, succeeds: false }, learner, sched, &PerConfig::default(), 0).unwrap();
    t.state.episodes =
        (0..).find(|&e| TaskSchedule::episode_seed(0, e).is_multiple_of(2) == episode_seed.is_multiple_of(2)).unwrap();
    let m = t.run_row(|_| {}).unwrap();
    let b = t.buffer.gather(&(0..t.buffer.len()).collect::<Vec<_>>());
    assert_eq!(t.state.steps, if episode_seed.is_multiple_of(2) { 4 } else { 6 }, "every step is counted");
    let tuples = (0..b.len()).map(|i| (b.states[i], b.rewards[i], b.next_states[i], b.terminated[i] != 0.0));
    (tuples.collect(), m.ret)
}

fn stored_steps(cfg: TaskDqnConfig, episode_seed: u64) -> Vec<(f32, f32, f32, bool)> {
    chain_episode(cfg, episode_seed).0
}

/// With `n_step` = 3 every bootstrapped transition spans 3 steps, the ones
/// a success ends are stored short and terminal, and the tail of an episode
/// that reaches the step limit is dropped.
#[test]
fn n_step_transitions_carry_n_rewards_and_end_at_a_success() {
    let stored = |n_step: usize, episode_seed: u64| stored_steps(TaskDqnConfig { n_step, ..small_dqn() }, episode_seed);
    // success at step 4: rewards −1, −2, −3, 0
    assert_eq!(
        stored(3, 0),
        vec![
            (0.0, -1.0 + 0.5 * -2.0 + 0.25 * -3.0, 3.0, false),
            (1.0, -2.0 + 0.5 * -3.0, 4.0, true),
            (2.0, -3.0, 4.0, true),
            (3.0, 0.0, 4.0, true),
        ]
    );
    // the step limit at 6: rewards −1 … −6; the steps from 4 and 5 would bootstrap early
    assert_eq!(
        stored(3, 1),
        vec![
            (0.0, -1.0 - 1.0 - 0.75, 3.0, false),
            (1.0, -2.0 - 1.5 - 1.0, 4.0, false),
            (2.0, -3.0 - 2.0 - 1.25, 5.0, false),
            (3.0, -4.0 - 2.5 - 1.5, 6.0, false),
        ]
    );
    // one step: every step as it came
    assert_eq!(stored(1, 1).len(), 6);
    assert_eq!(stored(1, 0)[3], (3.0, 0.0, 4.0, true));
    assert!((TaskDqnConfig { n_step: 3, gamma: 0.5, ..small_dqn() }.bootstrap_discount() - 0.125).abs() < 1e-12);
    assert!(TaskDqnConfig { n_step: 0, ..small_dqn() }.validate().unwrap_err().contains("dqn.n_step"));
}

/// `shaping` = c adds c·(γ·Φ(s′) − Φ(s)) to each stored reward, Φ the share
/// of constraint parts held and 0 after the success; the metrics keep the
/// task's return, and the target's floor moves down by c.
#[test]
fn shaping_adds_the_potential_difference_and_leaves_the_metrics_alone() {
    let shaped = TaskDqnConfig { shaping: 4.0, ..small_dqn() };
    // success at step 4; parts 0 → 1/4 → 2/4 → 3/4 → (terminal) 0
    let (tuples, ret) = chain_episode(shaped.clone(), 0);
    let rewards: Vec<f32> = tuples.iter().map(|t| t.1).collect();
    assert_eq!(rewards, vec![-1.0 + 0.5, -2.0, -3.0 - 0.5, -3.0]);
    assert_eq!(ret, -6.0, "the task's own return");
    // with 2-step transitions the shaped rewards are summed as they are
    let two = stored_steps(TaskDqnConfig { n_step: 2, ..shaped.clone() }, 0);
    assert_eq!(two[0].1, -0.5 + 0.5 * -2.0);
    // a failed episode: Φ stays at 3/4 from step 3, so the later steps carry c·(γ − 1)·3/4
    let (tuples, ret) = chain_episode(shaped.clone(), 1);
    assert_eq!(tuples[4].1, -5.0 + 4.0 * (0.5 * 0.75 - 0.75));
    assert_eq!(ret, -21.0);
    assert_eq!(stored_steps(small_dqn(), 0)[0].1, -1.0, "off by default");
    let l = DqnLearner::new(TaskDqnConfig { gamma: 0.5, ..shaped }, (-10.0, 0.0), |p| Mlp::new(&(p / "q"), 1, &[8], 2))
        .unwrap();
    assert_eq!(l.clip(), (-24.0, 0.0));
    assert!(TaskDqnConfig { shaping: -1.0, ..small_dqn() }.validate().unwrap_err().contains("dqn.shaping = -1"));
}
