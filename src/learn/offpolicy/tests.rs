use super::*;
use crate::env::high::{FlatEnv, HighLevelConfig, HighLevelEnv, OraclePolicy};
use crate::family::Family;
use crate::task::Task;
use hal_kinematic::{KinematicBackend, KinematicConfig};

fn kinematic() -> KinematicBackend {
    KinematicBackend::new(KinematicConfig::default())
}

/// One constraint that one instruction of I achieves: the agent must learn to name it.
fn one_instruction_env() -> HighLevelEnv<KinematicBackend, OraclePolicy> {
    let text = "task blue_left\nreset until at most 0 hold\nconstraint \"There is a red ball; are there any blue balls left of it?\"\n";
    let task = Task::parse("blue_left.task", text).unwrap();
    let set = Family::shipped("clevr_standard").unwrap().instructions().unwrap();
    // T′ = 3 with early stopping keeps the scripted oracle's lookahead cheap
    let cfg = HighLevelConfig { max_steps: 10, steps_per_instruction: 3, stop_early: true };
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
}

#[test]
fn epsilon_falls_linearly_over_the_first_fraction() {
    let c = TaskDqnConfig::default();
    assert_eq!(c.epsilon(0, 2_000_000), 1.0);
    assert!((c.epsilon(150_000, 2_000_000) - 0.525).abs() < 1e-12);
    assert!((c.epsilon(300_000, 2_000_000) - 0.05).abs() < 1e-12);
    assert!((c.epsilon(1_999_999, 2_000_000) - 0.05).abs() < 1e-12);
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
