//! A seconds-long smoke training on the real low-level environment
//! (kinematic backend): the buffer fills exactly as HIR specifies, updates
//! run, the loss falls, and a checkpoint resumes.
#![cfg(feature = "learn")]

use hal::learn::env::{make_agent, make_env, LowConfig, Part, Setup};
use hal::learn::qnet::NetConfig;
use hal::learn::train::{GoalEnv, Schedule, Trainer};

fn config() -> LowConfig {
    let mut c = LowConfig {
        encoder: "onehot:1".parse().unwrap(),
        net: NetConfig { pair: vec![32, 32], head: vec![32], ..NetConfig::default() },
        schedule: Schedule {
            cycles: 6,
            episodes_per_cycle: 2,
            updates_per_episode: 15,
            warmup_cycles: 1,
            buffer_capacity: 50_000,
            checkpoint_every: 1,
            eval_episodes: 0,
            eval_every: 1,
            eval_epsilon: 0.0,
        },
        ..LowConfig::default()
    };
    c.dqn.lr = 1e-3;
    c.dqn.batch_size = 64;
    c.env.max_steps = 50;
    c
}

fn trainer(cfg: &LowConfig) -> Trainer<hal::learn::env::AnyEnv> {
    let setup = Setup::new(cfg).unwrap();
    let texts = setup.part(Part::Train).1;
    let env = make_env(cfg, &setup, Part::Train).unwrap();
    let mut agent = make_agent(cfg, &setup, env.features(), None).unwrap();
    agent.restrict_texts(texts);
    Trainer::new(env, agent, cfg.hir.clone(), cfg.schedule.clone(), cfg.seed).unwrap()
}

#[test]
fn smoke_training_fills_the_buffer_and_the_loss_falls() {
    let cfg = config();
    let mut t = trainer(&cfg);
    assert_eq!((t.env.num_actions(), t.env.state_width()), (40, 5 * hal::env::FEATURES));
    let warm = t.run_cycle(|_| {}).unwrap();
    assert_eq!((warm.env_steps, warm.updates), (100, 0));
    // HIR: at least the original tuple per step, plus relabels
    assert!(warm.buffer_len >= 100 && warm.transitions_per_step > 1.0, "{warm:?}");
    let mut losses = Vec::new();
    while !t.finished() {
        let m = t.run_cycle(|_| {}).unwrap();
        assert_eq!(m.updates, 30 * m.cycle as u64);
        assert_eq!(t.buffer.len() as u64, t.buffer.total_pushed());
        losses.push(m.loss);
    }
    assert!(losses.iter().all(|l| l.is_finite()));
    assert!(losses[losses.len() - 1] < losses[0], "loss did not fall: {losses:?}");

    // no HIR: exactly one transition per step
    let cfg2 = LowConfig { hir: hal::learn::hir::Relabel { enabled: false, ..Default::default() }, ..config() };
    let mut t2 = trainer(&cfg2);
    let m = t2.run_cycle(|_| {}).unwrap();
    assert_eq!((m.buffer_len, m.transitions_per_step), (100, 1.0));

    // checkpoint and resume
    let dir = std::env::temp_dir().join(format!("hal-learn-train-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    t.save_checkpoint(&dir).unwrap();
    let mut r = trainer(&cfg);
    r.load_checkpoint(&dir).unwrap();
    assert_eq!(r.state, t.state);
    assert_eq!(r.buffer, t.buffer);
    std::fs::remove_dir_all(&dir).unwrap();
}
