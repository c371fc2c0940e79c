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

/// The image setting: frames of the renderer, the 800 grid actions, the
/// FiLM convolutional network, and frames held as bytes in the pixel replay.
fn image_config() -> LowConfig {
    let mut c = config();
    c.obs = hal::learn::env::ObsKind::Image;
    c.conv = hal::learn::convnet::ConvNetConfig { channels: [4, 4, 4], goal_proj: 4, head: vec![8] };
    c.net.gru_hidden = 8;
    c.net.word_embed = 4;
    c.encoder = "language".parse().unwrap();
    c.dqn.batch_size = 8;
    c.env.max_steps = 6;
    c.env.movement_bonus = 0.25;
    c.replay_bytes = 400 * hal::learn::convnet::FRAME_BYTES;
    c.schedule.cycles = 4;
    c.schedule.updates_per_episode = 3;
    c
}

fn image_trainer(cfg: &LowConfig) -> Trainer<hal::learn::env::AnyEnv> {
    cfg.validate().unwrap();
    trainer(cfg).with_pixel_replay(cfg.replay_bytes).unwrap()
}

#[test]
fn the_image_low_level_trains_on_frames_and_resumes_bit_for_bit() {
    use hal::learn::pixels::LowReplay;
    let cfg = image_config();
    let mut t = image_trainer(&cfg);
    assert_eq!((t.env.num_actions(), t.env.state_width()), (800, 64 * 64 * 3));
    let warm = t.run_cycle(|_| {}).unwrap();
    assert_eq!((warm.env_steps, warm.updates), (12, 0));
    let LowReplay::Pixels(p) = &t.buffer else { panic!("frames are held as bytes") };
    // within an episode each step adds one frame, not two
    assert_eq!((p.steps(), p.frames()), (12, 14));
    let learnt = t.run_cycle(|_| {}).unwrap();
    assert_eq!(learnt.updates, 6);
    assert!(learnt.loss.is_finite() && learnt.q_mean.is_finite(), "{learnt:?}");

    let dir = std::env::temp_dir().join(format!("hal-learn-image-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    t.save_checkpoint(&dir).unwrap();
    let mut r = image_trainer(&cfg);
    r.load_checkpoint(&dir).unwrap();
    assert_eq!((&r.state, &r.buffer), (&t.state, &t.buffer));
    let (a, b) = (t.run_cycle(|_| {}).unwrap(), r.run_cycle(|_| {}).unwrap());
    assert_eq!((a.loss, a.q_mean, a.goals_per_episode), (b.loss, b.q_mean, b.goals_per_episode));
    std::fs::remove_dir_all(&dir).unwrap();

    // a frame is what the renderer drew, as bytes
    let mut env = hal::learn::env::make_env(&cfg, &Setup::new(&cfg).unwrap(), Part::Train).unwrap();
    let s = env.reset(3);
    assert!(s.iter().all(|&v| v.fract() == 0.0 && (0.0..=255.0).contains(&v)));
    assert!(s.iter().any(|&v| v != s[0]), "a blank frame");
    // prioritized replay needs rows
    let per = LowConfig { replay: hal::learn::per::PerConfig { prioritized: true, ..Default::default() }, ..cfg };
    assert!(per.validate().unwrap_err().to_string().contains("replay.prioritized"));
}

/// `hal train low --obs image` from the command line: it trains, says what
/// its pixel replay holds, resumes, and `hal eval low` evaluates it (and
/// records it, where rerun is built in).
#[test]
fn the_image_low_level_trains_resumes_and_evaluates_from_the_cli() {
    use crate::common::{hal, stdout};
    let dir = crate::common::tmp("learn-train", "image-cli");
    let run = dir.join("run");
    let config = dir.join("tiny.toml");
    let tiny = "obs = \"image\"\nreplay_bytes = 4915200\n[env]\nmax_steps = 5\nmovement_bonus = 0.25\n\
                [schedule]\ncycles = 2\nepisodes_per_cycle = 2\nupdates_per_episode = 2\nwarmup_cycles = 1\n\
                checkpoint_every = 1\neval_episodes = 0\n[dqn]\nbatch_size = 4\n\
                [net]\nword_embed = 4\ngru_hidden = 8\n[conv]\nchannels = [4, 4, 4]\ngoal_proj = 4\nhead = [8]\n";
    std::fs::write(&config, tiny).unwrap();
    let (c, r) = (config.to_str().unwrap(), run.to_str().unwrap());
    let out = stdout(&hal(&["train", "low", "--config", c, "--out", r, "--quiet"]));
    assert!(out.contains("image observations, 800 actions"), "{out}");
    assert!(out.contains("pixel replay: at most 2000000 transitions, 400 frames of 12288 bytes"), "{out}");
    let out = stdout(&hal(&["train", "low", "--out", r, "--cycles", "3", "--quiet"]));
    assert!(out.contains("resuming") && out.contains("cycle    2"), "{out}");
    let out = stdout(&hal(&["eval", "low", "--checkpoint", r, "--episodes", "2", "--epsilon", "0"]));
    assert!(out.contains("goals per episode:") && out.contains("over 2 episodes"), "{out}");
    #[cfg(feature = "rerun")]
    {
        let rrd = dir.join("eval.rrd");
        let out =
            stdout(&hal(&["eval", "low", "--checkpoint", r, "--episodes", "1", "--rerun", rrd.to_str().unwrap()]));
        assert!(out.contains("recorded 1 episodes"), "{out}");
        assert!(std::fs::metadata(&rrd).unwrap().len() > 12_288, "the frames are in the recording");
    }
    // a bad observation kind is named
    let o = hal(&["train", "low", "--obs", "pixels", "--out", dir.join("bad").to_str().unwrap()]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("pixels"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--device`: `auto` takes the CPU where libtorch sees no CUDA device and says
/// so in the run's first line; `cuda` there is an error that names the flag,
/// and leaves no run directory behind; a run trained on one device evaluates
/// on another (the checkpoint holds no device).
#[test]
fn the_device_flag_resolves_names_itself_and_refuses_a_missing_gpu() {
    use crate::common::{hal, stdout};
    let dir = crate::common::tmp("learn-train", "device");
    let (run, config) = (dir.join("run"), dir.join("tiny.toml"));
    let tiny = "[env]\nmax_steps = 5\n[schedule]\ncycles = 2\nepisodes_per_cycle = 2\nupdates_per_episode = 2\n\
                warmup_cycles = 1\ncheckpoint_every = 1\neval_episodes = 0\n[dqn]\nbatch_size = 4\n";
    std::fs::write(&config, tiny).unwrap();
    let (c, r) = (config.to_str().unwrap(), run.to_str().unwrap());
    let auto = if tch::Cuda::is_available() { "device cuda:0" } else { "device cpu" };
    let out = stdout(&hal(&["train", "low", "--config", c, "--device", "auto", "--out", r, "--quiet"]));
    assert!(out.contains(auto), "{out}");
    let out = stdout(&hal(&["eval", "low", "--checkpoint", r, "--episodes", "2", "--device", "cpu"]));
    assert!(out.contains("goals per episode:"), "{out}");
    if !tch::Cuda::is_available() {
        let missing = dir.join("missing");
        for args in [
            vec!["train", "low", "--config", c, "--device", "cuda", "--out", missing.to_str().unwrap()],
            vec!["eval", "low", "--checkpoint", r, "--episodes", "1", "--device", "cuda"],
            vec!["train", "bench", "--device", "cuda"],
        ] {
            let o = hal(&args);
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(!o.status.success() && err.contains("--device cuda") && err.contains("no CUDA device"), "{err}");
        }
        assert!(!missing.exists(), "a refused device leaves no run directory");
    }
    let o = hal(&["train", "low", "--device", "tpu", "--out", dir.join("bad").to_str().unwrap()]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("tpu"));
    std::fs::remove_dir_all(&dir).unwrap();
}
