use super::*;
use crate::env::high::{HighLevelConfig, OraclePolicy};
use crate::family::Family;
use crate::learn::generator::{GeneratorConfig, GeneratorTrainer};
use hal_kinematic::KinematicConfig;
use rand::SeedableRng;

fn t(v: &[f32], shape: &[i64]) -> Tensor {
    Tensor::from_slice(v).view(shape)
}

#[test]
fn the_tanh_gaussian_log_prob_matches_hand_computed_values() {
    // ε = 0, log σ = 0, u = 0: 2 × (−½ log 2π) = −1.837877
    let l = tanh_gaussian_log_prob(&t(&[0.0, 0.0], &[1, 2]), &t(&[0.0, 0.0], &[1, 2]), &t(&[0.0, 0.0], &[1, 2]));
    assert!((l.double_value(&[0]) + 1.837_877).abs() < 1e-5, "{l}");
    // ε = 0.5, log σ = ln 2, u = 1: −0.125 − 0.693147 − 0.918939 − log(1 − tanh²1) = −1.737086 + 0.867561
    let l = tanh_gaussian_log_prob(&t(&[0.5], &[1, 1]), &t(&[2f32.ln()], &[1, 1]), &t(&[1.0], &[1, 1]));
    assert!((l.double_value(&[0]) + 0.869_525).abs() < 1e-5, "{l}");
    // far out, where 1 − tanh² underflows in f32, the stable form stays finite
    let l = tanh_gaussian_log_prob(&t(&[0.0], &[1, 1]), &t(&[0.0], &[1, 1]), &t(&[30.0], &[1, 1]));
    let expected = -0.918_939 - 2.0 * (std::f64::consts::LN_2 - 30.0);
    assert!((l.double_value(&[0]) - expected).abs() < 1e-3, "{l} vs {expected}");
}

#[test]
fn bad_settings_name_the_key() {
    let bad = SacConfig { tau: 0.0, ..SacConfig::default() };
    assert!(bad.validate().unwrap_err().contains("sac.tau"));
    let bad = SacConfig { hidden: vec![], ..SacConfig::default() };
    assert!(bad.validate().unwrap_err().contains("sac.hidden"));
    let bad = SacConfig { gamma: 1.0, ..SacConfig::default() };
    assert!(bad.validate().unwrap_err().contains("sac.gamma"));
    SacConfig::default().validate().unwrap();
}

/// A contextual bandit: two states, each with its best action; every step
/// ends the episode with reward −‖a − a*(s)‖². SAC's deterministic action
/// must come close to a*(s) in each state, and α must fall as the policy
/// narrows towards the target entropy.
#[test]
fn sac_learns_the_best_action_of_a_toy_problem() {
    tch::manual_seed(0);
    let cfg = SacConfig {
        hidden: vec![32, 32],
        lr_actor: 3e-3,
        lr_critic: 3e-3,
        lr_alpha: 3e-3,
        batch_size: 64,
        ..Default::default()
    };
    let mut sac = Sac::new(cfg, 2, 2).unwrap();
    let best = [[0.5f32, -0.3], [-0.6, 0.2]];
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut data: Vec<(usize, [f32; 2])> = Vec::new();
    let state = |k: usize| if k == 0 { [1.0f32, 0.0] } else { [0.0, 1.0] };
    let reward = |k: usize, a: &[f32]| -((a[0] - best[k][0]).powi(2) + (a[1] - best[k][1]).powi(2));
    let first_alpha = sac.alpha();
    for i in 0..1500 {
        let k = i % 2;
        let a = sac.act(&state(k), false, &mut rng);
        data.push((k, [a[0], a[1]]));
        if data.len() >= 64 {
            let picks: Vec<usize> = (0..64).map(|_| rng.random_range(0..data.len())).collect();
            let b = SacBatch {
                states: picks.iter().flat_map(|&j| state(data[j].0)).collect(),
                actions: picks.iter().flat_map(|&j| data[j].1).collect(),
                rewards: picks.iter().map(|&j| reward(data[j].0, &data[j].1)).collect(),
                next_states: picks.iter().flat_map(|&j| state(data[j].0)).collect(),
                terminated: vec![1.0; 64],
            };
            let u = sac.update(&b, &mut rng);
            assert!(u.critic_loss.is_finite() && u.actor_loss.is_finite());
        }
    }
    for (k, b) in best.iter().enumerate() {
        let a = sac.act(&state(k), true, &mut rng);
        let err = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        assert!(err < 0.1, "state {k}: action {a:?}, best {b:?}");
    }
    assert!(sac.alpha() < first_alpha, "α {} from {first_alpha}", sac.alpha());
    assert_eq!(sac.updates, 1500 - 63);
}

#[test]
fn the_target_networks_follow_by_tau() {
    tch::manual_seed(2);
    let mut sac = Sac::new(SacConfig { hidden: vec![8], tau: 0.25, ..Default::default() }, 3, 2).unwrap();
    let name = "q1.l0.weight";
    let before = sac.target_vs.variables()[name].copy();
    tch::no_grad(|| {
        let _ = sac.critic_vs.variables()[name].shallow_clone().fill_(1.0);
    });
    sac.soft_update();
    let after = sac.target_vs.variables()[name].copy();
    let expected = before * 0.75 + 0.25;
    assert!(after.allclose(&expected, 1e-6, 1e-6, false));
}

#[test]
fn the_action_ring_round_trips_and_rejects_damage() {
    let dir = tempfile::tempdir().unwrap();
    let mut ring = ActionRing::new(4, 3);
    ring.set(2, &[0.5, -1.0, 0.25]);
    ring.set(0, &[1.0, 0.0, -0.5]);
    assert_eq!(ring.gather(&[2, 0]), vec![0.5, -1.0, 0.25, 1.0, 0.0, -0.5]);
    let p = dir.path().join("actions.bin");
    ring.save(&p).unwrap();
    assert_eq!(ActionRing::load(&p, 4, 3).unwrap(), ring);
    let e = ActionRing::load(&p, 5, 3).unwrap_err().to_string();
    assert!(e.contains("room for 5"), "{e}");
    let mut bytes = std::fs::read(&p).unwrap();
    bytes.truncate(30);
    std::fs::write(&p, &bytes).unwrap();
    assert!(ActionRing::load(&p, 4, 3).unwrap_err().to_string().contains("bytes"));
}

/// An untrained generator of the diverse family in a run directory.
fn generator_run(dir: &Path) -> Decoder {
    let cfg = GeneratorConfig { sentences: 64, batch: 8, hidden: 16, ..GeneratorConfig::default() };
    let trainer = GeneratorTrainer::new(cfg.clone()).unwrap();
    trainer.save_checkpoint(dir).unwrap();
    std::fs::write(dir.join("config.toml"), toml::to_string(&cfg).unwrap()).unwrap();
    Decoder::load(dir).unwrap()
}

fn sentence_env(decoder: Decoder) -> SentenceEnv<KinematicBackend, OraclePolicy> {
    let set = Family::shipped("clevr_diverse").unwrap().instructions().unwrap();
    let task = Task::shipped("color_ordering").unwrap().clone();
    let cfg = HighLevelConfig { max_steps: 6, ..HighLevelConfig::default() };
    let backend = KinematicBackend::new(KinematicConfig::default());
    let env = HighLevelEnv::new(backend, set, task, OraclePolicy::default(), cfg).unwrap();
    SentenceEnv::new(env, decoder, 1.0).unwrap()
}

#[test]
fn a_latent_names_its_program_or_passes() {
    let dir = tempfile::tempdir().unwrap();
    let mut env = sentence_env(generator_run(dir.path()));
    assert_eq!(env.action_dim(), 10);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut state = env.reset(5).unwrap();
    for _ in 0..6 {
        let a = uniform(10, &mut rng);
        let (latent, sentence, goal) = env.read(&a);
        assert_eq!(latent, a, "noise_scale 1 keeps the action");
        let s = env.step(&a).unwrap();
        assert_eq!((&s.sentence, s.goal), (&sentence, goal), "decoding is deterministic");
        let set = env.high().low().supervisor().instructions();
        assert_eq!(goal, sentence.program.as_ref().ok().and_then(|p| set.meaning_of(p)));
        match goal {
            Some(m) => {
                assert_eq!(s.step.low_steps, 5);
                assert_eq!(env.high().low().goal(), Some(m));
            }
            None => {
                assert_eq!((s.step.low_steps, s.step.instruction_holds), (0, None));
                assert_eq!(s.step.state, state, "no goal, no push");
            }
        }
        state = s.step.state;
    }
    assert!(env.step(&[0.0; 3]).unwrap_err().to_string().contains("3 numbers"));
    let (_, label) = env.label(&[0.1; 10]);
    assert!(label.contains("latent: (+0.10"), "{label}");
}

#[test]
fn a_generator_of_another_family_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    // the diverse family's meanings name the looked-for object's shape; clevr_diverse_colors' never do
    let set = Family::shipped("clevr_diverse_colors").unwrap().instructions().unwrap();
    let task = Task::shipped("color_ordering").unwrap().clone();
    let backend = KinematicBackend::new(KinematicConfig::default());
    let env = HighLevelEnv::new(backend, set, task, OraclePolicy::default(), HighLevelConfig::default()).unwrap();
    let e = SentenceEnv::new(env, generator_run(dir.path()), 1.0).unwrap_err().to_string();
    assert!(e.contains("`clevr_diverse`, which shares no meaning with the low level's 240 instructions"), "{e}");
}

#[test]
fn the_open_mask_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let set = Family::shipped("clevr_diverse").unwrap().instructions().unwrap();
    let task = Task::shipped("color_ordering").unwrap().clone();
    let cfg = HighLevelConfig { mask: crate::env::high::InstructionMask::Open, ..HighLevelConfig::default() };
    let env =
        HighLevelEnv::new(KinematicBackend::new(KinematicConfig::default()), set, task, OraclePolicy::default(), cfg)
            .unwrap();
    let e = SentenceEnv::new(env, generator_run(dir.path()), 1.0).unwrap_err().to_string();
    assert!(e.contains("mask"), "{e}");
}

/// Two rows straight through equal one row, a checkpoint, a fresh trainer
/// that loads it, and a second row: metrics and weights bit for bit.
#[test]
fn a_resumed_run_continues_bit_for_bit() {
    let gen = tempfile::tempdir().unwrap();
    let run = tempfile::tempdir().unwrap();
    generator_run(gen.path());
    let schedule = TaskSchedule {
        total_steps: 1000,
        learning_starts: 1,
        train_every: 2,
        buffer_capacity: 100,
        log_every: 2,
        checkpoint_every: 2,
        eval_every: 4,
        eval_episodes: 1,
        eval_epsilon: 0.0,
    };
    let cfg = SacConfig { hidden: vec![16], batch_size: 4, ..SacConfig::default() };
    let fresh = || {
        let env = sentence_env(Decoder::load(gen.path()).unwrap());
        SacTrainer::new(env, cfg.clone(), schedule.clone(), 9).unwrap()
    };
    let mut straight = fresh();
    let a = straight.run_row(|_| {}).unwrap();
    let b = straight.run_row(|_| {}).unwrap();
    assert!(b.updates > 0 && b.critic_loss.is_finite(), "{b:?}");
    assert!(b.eval_success_rate.is_finite(), "row 1 evaluates (every 4 episodes)");

    let mut first = fresh();
    let a2 = first.run_row(|_| {}).unwrap();
    first.save_checkpoint(run.path()).unwrap();
    let mut resumed = fresh();
    resumed.load_checkpoint(run.path()).unwrap();
    let b2 = resumed.run_row(|_| {}).unwrap();
    // by their CSV rows (NaN where nothing was measured), without the timings
    let same = |x: &SacMetrics, y: &SacMetrics| {
        let untimed = |m: &SacMetrics| SacMetrics { wall_s: 0.0, steps_per_s: 0.0, ..m.clone() }.csv();
        untimed(x) == untimed(y)
    };
    assert!(same(&a, &a2), "{a:?}\n{a2:?}");
    assert!(same(&b, &b2), "{b:?}\n{b2:?}");
    let w = |s: &SacTrainer<SentenceEnv<KinematicBackend, OraclePolicy>>| {
        s.agent.actor_vs.variables()["pi.l0.weight"].copy()
    };
    assert!(w(&straight).equal(&w(&resumed)));
    assert_eq!(straight.actions, resumed.actions);
}
