//! The `hal train …` and `hal eval …` subcommands (clap), kept in the library
//! so the binary only forwards to them.

use super::bench;
use super::encoder::{EncoderKind, GoalTexts};
use super::env::{self as lenv, BackendKind, LowConfig, Part, Preset, Setup, SplitChoice};
use super::qnet::NetConfig;
use super::train::{self, append_metrics, mean_std, GoalEnv, Trainer};
use clap::{Args, Subcommand};
use miette::{miette, IntoDiagnostic, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `hal train low`.
#[derive(Debug, Args)]
pub struct TrainLowArgs {
    /// the world: push (the CLEVR table) or crafting (the eight modules of policy sketches)
    #[arg(long, value_enum, default_value = "push")]
    pub world: crate::crafting::WorldKind,
    /// crafting: total environment steps (overrides the schedule)
    #[arg(long)]
    pub steps: Option<u64>,
    /// crafting: one network per module (separate, the paper) or one conditioned on the module (shared)
    #[arg(long, value_enum)]
    pub net: Option<super::crafting::ModuleNet>,
    /// configuration file (TOML; default: the built-in defaults = configs/low_state.toml;
    /// configs/low_paper.toml: the paper's values; configs/long_language.toml: the tuned ones)
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// a named schedule applied over the configuration
    #[arg(long, value_enum)]
    pub preset: Option<Preset>,
    /// physics backend
    #[arg(long, value_enum)]
    pub backend: Option<BackendKind>,
    /// what the agent observes: state (object rows) or image (64 × 64 frames, the 800 grid
    /// actions; configs/low_image_cpu.toml holds CPU-scale values for it)
    #[arg(long, value_enum)]
    pub obs: Option<lenv::ObsKind>,
    /// instruction encoder: language, onehot:N, bow, autoencoder
    #[arg(long)]
    pub encoder: Option<EncoderKind>,
    /// turn hindsight instruction relabeling off (the "no HIR" ablation)
    #[arg(long)]
    pub no_hir: bool,
    /// instruction split
    #[arg(long, value_enum)]
    pub split: Option<SplitChoice>,
    /// seed
    #[arg(long)]
    pub seed: Option<u64>,
    /// total cycles (overrides the schedule)
    #[arg(long)]
    pub cycles: Option<usize>,
    /// run directory (default runs/<name>__<seed>__<time>); an existing run there is resumed
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// no progress bar (log one line per cycle instead)
    #[arg(long)]
    pub quiet: bool,
    /// where the networks run: cpu, cuda (an error without a CUDA device) or auto
    #[arg(long, value_enum, default_value = "cpu")]
    pub device: super::device::DeviceChoice,
}

/// Arguments of `hal eval low`.
#[derive(Debug, Args)]
pub struct EvalLowArgs {
    /// the world: push, or crafting (each task's sketch run with the modules, per task)
    #[arg(long, value_enum, default_value = "push")]
    pub world: crate::crafting::WorldKind,
    /// a run directory (or its checkpoint/ directory)
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// episodes
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// which instructions of the run's split
    #[arg(long, value_enum, default_value = "train")]
    pub split: Part,
    /// ε of the evaluation policy (1: the random baseline)
    #[arg(long, default_value_t = 0.05)]
    pub epsilon: f64,
    /// seed of the first episode
    #[arg(long, default_value_t = 1_000_000)]
    pub seed: u64,
    /// physics backend (default: the run's)
    #[arg(long, value_enum)]
    pub backend: Option<BackendKind>,
    /// steps on one goal before another is drawn (default: the run's, 10); 0: a goal is
    /// renewed only when it is reached (the two protocols of Table 1)
    #[arg(long, value_name = "STEPS")]
    pub steps_per_goal: Option<u32>,
    /// where the networks run: cpu, cuda (an error without a CUDA device) or auto
    #[arg(long, value_enum, default_value = "cpu")]
    pub device: super::device::DeviceChoice,
    /// also record the evaluation episodes to this rerun file (.rrd); the
    /// figures are the same as without it
    #[cfg(feature = "rerun")]
    #[arg(long, value_name = "FILE")]
    pub rerun: Option<PathBuf>,
}

/// `hal eval …`
#[derive(Debug, Subcommand)]
pub enum EvalCommand {
    /// Evaluate a low-level policy: goals per episode, mean ± std.
    Low(EvalLowArgs),
    /// Evaluate a high-level policy (or random instructions): success rate and mean return.
    High(super::cli_task::EvalTaskArgs),
    /// Evaluate a flat double DQN on pushes (or random pushes): success rate and mean return.
    Flat(super::cli_task::EvalTaskArgs),
}

/// `hal train …`
#[derive(Debug, Subcommand)]
pub enum TrainCommand {
    /// Train the low-level policy π_l(a | s, g) with HIR and double DQN.
    Low(TrainLowArgs),
    /// Train the high-level policy π_h(g | s): a double DQN whose actions are instructions
    /// for a frozen low level (HAL).
    High(super::cli_task::TrainTaskArgs),
    /// Train the flat baseline: a double DQN on the pushes themselves.
    Flat(super::cli_task::TrainTaskArgs),
    /// Train the sentence generator (InfoGAN + vector quantisation, paper App. A) on a family's texts.
    Generator(super::generator::TrainGeneratorArgs),
    /// Measure double-DQN updates per second for the default and the reference widths.
    Bench {
        /// minibatch size
        #[arg(long, default_value_t = 128)]
        batch: usize,
        /// updates per timed round
        #[arg(long, default_value_t = 20)]
        updates: usize,
        /// timed rounds (the median is printed)
        #[arg(long, default_value_t = 5)]
        rounds: usize,
        /// libtorch intra-op threads (0: libtorch's default)
        #[arg(long, default_value_t = 0)]
        threads: i32,
        /// encoder
        #[arg(long, default_value = "language")]
        encoder: EncoderKind,
        /// the setting: state (object rows) or image (frames: rendering, an environment step,
        /// and updates of the CPU-scale and the reference's image networks)
        #[arg(long, value_enum, default_value = "state")]
        obs: lenv::ObsKind,
        /// image: seconds of measuring per figure
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// where the networks run: cpu, cuda or auto
        #[arg(long, value_enum, default_value = "cpu")]
        device: super::device::DeviceChoice,
    },
}

/// Runs `hal train …`.
pub fn train(cmd: TrainCommand, out: &mut impl Write) -> Result<()> {
    use super::cli_crafting as cc;
    use super::crafting::CraftAgent;
    use crate::crafting::WorldKind::Crafting;
    match cmd {
        TrainCommand::Low(a) if a.world == Crafting => {
            cc::refuse_push_flags(
                "hal train low",
                &[
                    ("--preset", a.preset.is_some()),
                    ("--backend", a.backend.is_some()),
                    ("--obs", a.obs.is_some()),
                    ("--encoder", a.encoder.is_some()),
                    ("--no-hir", a.no_hir),
                    ("--split", a.split.is_some()),
                    ("--cycles", a.cycles.is_some()),
                ],
            )?;
            let o = cc::CraftTrainOpts {
                config: a.config,
                seed: a.seed,
                steps: a.steps,
                out: a.out,
                quiet: a.quiet,
                net: a.net,
                device: a.device,
                ..Default::default()
            };
            cc::train(CraftAgent::Low, &o, out)
        }
        TrainCommand::High(a) if a.world == Crafting => train_crafting_task(CraftAgent::High, a, out),
        TrainCommand::Flat(a) if a.world == Crafting => train_crafting_task(CraftAgent::Flat, a, out),
        TrainCommand::Low(args) => {
            if args.steps.is_some() || args.net.is_some() {
                return Err(miette!("--steps and --net are the crafting world's (`--world crafting`); the push world's low level counts --cycles"));
            }
            train_low(&args, out)
        }
        TrainCommand::High(args) => super::cli_task::train_task(super::high::AgentKind::High, &args, out),
        TrainCommand::Flat(args) => super::cli_task::train_task(super::high::AgentKind::Flat, &args, out),
        TrainCommand::Generator(args) => super::generator::train_cli(&args, out),
        TrainCommand::Bench { batch, obs: lenv::ObsKind::Image, threads, seconds, device, .. } => {
            if threads > 0 {
                tch::set_num_threads(threads);
            }
            bench_image(batch, seconds, resolve(device)?, out)
        }
        TrainCommand::Bench { batch, updates, rounds, threads, encoder, device, .. } => {
            let device = resolve(device)?;
            if threads > 0 {
                tch::set_num_threads(threads);
            }
            if matches!(encoder, EncoderKind::Autoencoder) {
                return Err(miette::miette!(
                    "bench: the autoencoder encoder needs a trained auto-encoder; bench `language` instead"
                ));
            }
            let set = crate::family::Family::shipped("clevr_standard")
                .expect("shipped family")
                .instructions()
                .map_err(miette::Report::new)?;
            let goals = GoalTexts::of_set(&set).map_err(miette::Report::new)?;
            writeln!(out, "double-DQN update throughput, batch {batch}, 5 objects × 13 features, encoder {encoder}, {} libtorch threads, device {}", tch::get_num_threads(), super::device::name(device)).into_diagnostic()?;
            writeln!(out, "{:<34} {:>10} {:>12} {:>12}", "widths", "params", "updates/s", "acts/s")
                .into_diagnostic()?;
            for (label, net) in [
                ("ours: pair 64-64, head 64-64", NetConfig::default()),
                ("reference: pair 512-256-64, head 512-512", NetConfig::reference()),
            ] {
                let r = bench::measure(label, &net, encoder, &goals, 5, 13, batch, updates, rounds, device)
                    .map_err(miette::Report::new)?;
                writeln!(out, "{:<34} {:>10} {:>12.1} {:>12.1}", r.label, r.parameters, r.updates_per_s, r.acts_per_s)
                    .into_diagnostic()?;
            }
            Ok(())
        }
    }
}

/// `hal train bench --obs image`.
fn bench_image(batch: usize, seconds: f64, device: tch::Device, out: &mut impl Write) -> Result<()> {
    use super::convnet::ConvNetConfig;
    let cfg = LowConfig::default();
    let setup = Setup::new(&cfg).map_err(report)?;
    let net = NetConfig::default().with_reference_gru();
    let widths = [
        ("CPU scale: conv 16-32-32, head 64-32", ConvNetConfig::cpu()),
        ("reference: conv 48-128-64, head 100-32", ConvNetConfig::default()),
    ];
    let r = bench::measure_image(&widths, &net, &setup.goals, batch, seconds, device).map_err(report)?;
    let line = |t: &crate::bench::Timing| {
        let cpu = t.cpu.map_or("—".into(), |c| format!("{:.1}", 1.0 / c.as_secs_f64()));
        format!("{:>12.1} {:>12}", 1.0 / t.wall.as_secs_f64(), cpu)
    };
    writeln!(
        out,
        "the image setting, {} libtorch threads, networks on {}; per second by wall clock and by the thread's CPU time",
        tch::get_num_threads(),
        super::device::name(device)
    )
    .into_diagnostic()?;
    writeln!(out, "{:<48} {:>12} {:>12}", "", "wall", "CPU").into_diagnostic()?;
    writeln!(out, "{:<48} {}", "rendered frames (64 × 64, five spheres)", line(&r.render)).into_diagnostic()?;
    writeln!(out, "{:<48} {}", "environment steps with a frame (kinematic)", line(&r.env_step)).into_diagnostic()?;
    for (label, params, update, act) in &r.networks {
        writeln!(out, "{label} ({params} parameters)").into_diagnostic()?;
        writeln!(out, "{:<48} {}", format!("  updates at batch {batch}"), line(update)).into_diagnostic()?;
        writeln!(out, "{:<48} {}", "  greedy actions at batch 1", line(act)).into_diagnostic()?;
    }
    Ok(())
}

fn train_crafting_task(
    agent: super::crafting::CraftAgent,
    a: super::cli_task::TrainTaskArgs,
    out: &mut impl Write,
) -> Result<()> {
    use super::cli_crafting as cc;
    let command = format!("hal train {agent}");
    let push = vec![
        ("--setting", a.setting.is_some()),
        ("--preset", a.preset.is_some()),
        ("--backend", a.backend.is_some()),
        ("--algo", a.algo.is_some()),
        ("--generator", a.generator.is_some()),
    ];
    cc::refuse_push_flags(&command, &push)?;
    if agent == super::crafting::CraftAgent::Flat && a.low.is_some() {
        return Err(miette!("--low is for `hal train high`: the flat agent acts on the primitive actions itself"));
    }
    let o = cc::CraftTrainOpts {
        config: a.config,
        task: a.task,
        low: a.low,
        seed: a.seed,
        steps: a.steps,
        out: a.out,
        quiet: a.quiet,
        net: None,
        device: a.device,
    };
    cc::train(agent, &o, out)
}

fn eval_crafting_task(
    agent: super::crafting::CraftAgent,
    a: super::cli_task::EvalTaskArgs,
    out: &mut impl Write,
) -> Result<()> {
    use super::cli_crafting as cc;
    cc::refuse_push_flags(
        &format!("hal eval {agent}"),
        &[("--low", a.low.is_some()), ("--backend", a.backend.is_some()), ("--low-epsilon", a.low_epsilon.is_some())],
    )?;
    let o = cc::CraftEvalOpts {
        checkpoint: a.checkpoint,
        episodes: a.episodes,
        epsilon: a.epsilon,
        seed: a.seed,
        random: a.random,
        task: a.task,
        open: a.open,
        failures: a.failures,
        device: a.device,
    };
    cc::eval(agent, &o, out)
}

/// What a run directory from before one text per goal and the anchor conditions is read with
/// (on stderr: the figures on stdout keep their form for scripts).
const LEGACY_NOTE: &str = "its config.toml predates [env] paraphrase: read with the choices the run was made with \
     (a paraphrase per step, no anchor conditions, systematic = systematic_any_form, clevr_standard's one_hop texts)";

fn report(e: train::TrainError) -> miette::Report {
    miette::Report::new(e)
}

/// The device `--device` names on this machine, or its error.
pub fn resolve(d: super::device::DeviceChoice) -> Result<tch::Device> {
    d.resolve().map_err(|e| miette!("{e}"))
}

/// Seconds since the Unix epoch as `YYYYMMDD-HHMMSS` (UTC).
pub(crate) fn timestamp() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // civil-from-days (H. Hinnant)
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    format!("{y:04}{m:02}{d:02}-{:02}{:02}{:02}", rem / 3600, rem / 60 % 60, rem % 60)
}

fn train_low(args: &TrainLowArgs, out: &mut impl Write) -> Result<()> {
    let device = resolve(args.device)?;
    // a run directory with a checkpoint is resumed with its frozen config
    let resume = args.out.as_ref().filter(|d| Trainer::<lenv::AnyEnv>::checkpoint_dir(d).is_some()).cloned();
    let cfg = if let Some(dir) = &resume {
        let (c, legacy) = LowConfig::load_frozen(&dir.join("config.toml")).map_err(report)?;
        let c = LowConfig {
            schedule: train::Schedule { cycles: args.cycles.unwrap_or(c.schedule.cycles), ..c.schedule },
            ..c
        };
        writeln!(out, "resuming {} (its frozen config.toml; other flags are ignored)", dir.display())
            .into_diagnostic()?;
        if legacy {
            eprintln!("{LEGACY_NOTE}");
        }
        c
    } else {
        let mut c = match &args.config {
            Some(p) => LowConfig::load(p).map_err(report)?,
            None => LowConfig::default(),
        };
        if let Some(p) = args.preset {
            c.apply_preset(p);
        }
        if let Some(b) = args.backend {
            c.backend = b;
        }
        if let Some(o) = args.obs {
            c.obs = o;
        }
        if let Some(e) = args.encoder {
            c.encoder = e;
            if e == EncoderKind::Autoencoder && c.texts_per_meaning == 0 {
                c.texts_per_meaning = 8;
            }
        }
        if args.no_hir {
            c.hir.enabled = false;
        }
        if let Some(s) = args.split {
            c.split = s;
        }
        if let Some(s) = args.seed {
            c.seed = s;
        }
        if let Some(n) = args.cycles {
            c.schedule.cycles = n;
        }
        c
    };
    cfg.validate().map_err(report)?;
    tch::set_num_threads(cfg.threads);
    let dir = match (&resume, &args.out) {
        (Some(d), _) | (None, Some(d)) => d.clone(),
        (None, None) => PathBuf::from("runs").join(format!("{}__{}__{}", cfg.name, cfg.seed, timestamp())),
    };
    std::fs::create_dir_all(&dir).into_diagnostic().map_err(|e| e.wrap_err(format!("creating {}", dir.display())))?;
    if resume.is_none() {
        let p = dir.join("config.toml");
        std::fs::write(&p, cfg.to_toml())
            .into_diagnostic()
            .map_err(|e| e.wrap_err(format!("writing {}", p.display())))?;
    }
    let setup = Setup::new(&cfg).map_err(report)?;
    let (pool, texts) = setup.part(Part::Train);
    let env = lenv::make_env(&cfg, &setup, Part::Train).map_err(report)?;
    let features = env.features();
    let latents = if cfg.encoder == EncoderKind::Autoencoder && resume.is_none() {
        let t = std::time::Instant::now();
        let ae = lenv::train_autoencoder(&cfg.autoencoder, &setup, cfg.seed).map_err(report)?;
        writeln!(
            out,
            "auto-encoder: {} texts reconstructed exactly after {} epochs ({:.1} s)",
            setup.set.len(),
            ae.epochs,
            t.elapsed().as_secs_f64()
        )
        .into_diagnostic()?;
        Some(ae.latents)
    } else {
        None
    };
    let mut agent = lenv::make_agent(&cfg, &setup, features, latents.as_ref()).map_err(report)?;
    agent.to_device(device);
    agent.restrict_texts(texts);
    let mut trainer = Trainer::new(env, agent, cfg.hir.clone(), cfg.schedule.clone(), cfg.seed)
        .and_then(|t| if cfg.obs == lenv::ObsKind::Image { t.with_pixel_replay(cfg.replay_bytes) } else { Ok(t) })
        .and_then(|t| t.with_prioritized(&cfg.replay))
        .map_err(report)?;
    if cfg.schedule.eval_episodes > 0 {
        trainer.eval_env = Some(lenv::make_env(&cfg, &setup, Part::Train).map_err(report)?);
    }
    let metrics = dir.join("metrics.csv");
    if resume.is_some() {
        trainer.load_checkpoint(&dir).map_err(report)?;
        train::truncate_metrics(&metrics, trainer.state.next_cycle).map_err(report)?;
    }
    let (test_pool, test_texts) = setup.part(Part::Test);
    writeln!(
        out,
        "run {}: encoder {}, backend {:?}, split {:?} ({} training meanings, {} texts; {} test meanings, {} texts), \
         paraphrase {:?}, anchor conditions {}, HIR {}, {} observations, {} actions, net {}, device {}",
        dir.display(),
        cfg.encoder,
        cfg.backend,
        cfg.split,
        pool.len(),
        // the family's training texts (the motion statements' follow them in the goal table)
        texts.iter().take(setup.set.len()).filter(|&&t| t).count(),
        test_pool.len(),
        test_texts.iter().filter(|&&t| t).count(),
        cfg.env.paraphrase,
        match (cfg.env.anchor_reward, cfg.env.anchor_achieved) {
            (true, true) => "on",
            (true, false) => "reward only",
            (false, true) => "V_t only",
            (false, false) => "off",
        },
        match (cfg.hir.enabled, &setup.motion) {
            (false, _) => "off".to_string(),
            (true, None) => "on".to_string(),
            (true, Some(m)) => format!("on with unary relabels over {} motion statements", m.meanings().len()),
        },
        cfg.obs,
        trainer.env.num_actions(),
        match cfg.obs {
            lenv::ObsKind::State => lenv::describe_net(&cfg.net),
            lenv::ObsKind::Image => lenv::describe_conv(&cfg),
        },
        super::device::name(device)
    )
    .into_diagnostic()?;
    if let super::pixels::LowReplay::Pixels(p) = &trainer.buffer {
        writeln!(
            out,
            "pixel replay: at most {} transitions, {} frames of {} bytes ({:.1} MiB when full)",
            p.capacity(),
            p.frame_capacity(),
            super::convnet::FRAME_BYTES,
            p.max_bytes() as f64 / (1 << 20) as f64
        )
        .into_diagnostic()?;
    }
    let epc = cfg.schedule.episodes_per_cycle as u64;
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(cfg.schedule.cycles as u64 * epc)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} episodes [{elapsed_precise}<{eta_precise}] {msg}",
        )
        .expect("a valid template"),
    );
    bar.set_position(trainer.state.next_cycle as u64 * epc);
    let mut last = None;
    while !trainer.finished() {
        let c = trainer.state.next_cycle;
        let (mut sum, mut n) = (0u64, 0u64);
        let m = trainer
            .run_cycle(|g| {
                sum += g as u64;
                n += 1;
                bar.inc(1);
                bar.set_message(format!("cycle {c}: {:.2} goals/episode", sum as f64 / n as f64));
            })
            .map_err(report)?;
        append_metrics(&metrics, &m).map_err(report)?;
        let line = format!(
            "cycle {:>4}  goals/ep {:>6.2}  eval {:>6.2}  ε {:.3}  loss {:.5}  Q {:.3}  buffer {}  {:.0} env steps/s  {:.1} updates/s",
            m.cycle, m.goals_per_episode, m.eval_goals_per_episode, m.epsilon, m.loss, m.q_mean, m.buffer_len, m.env_steps_per_s, m.updates_per_s
        );
        if args.quiet {
            writeln!(out, "{line}").into_diagnostic()?;
            out.flush().into_diagnostic()?;
        } else {
            bar.println(line);
        }
        if trainer.state.next_cycle.is_multiple_of(cfg.schedule.checkpoint_every) || trainer.finished() {
            trainer.save_checkpoint(&dir).map_err(report)?;
            let title = format!("{}: encoder {}, seed {}", cfg.name, cfg.encoder, cfg.seed);
            train::write_learning_curve(&metrics, &dir, &title).map_err(report)?;
        }
        last = Some(m);
    }
    bar.finish_and_clear();
    match last {
        Some(m) => {
            // the learned policy next to the random one, on the same episodes
            let n = 20;
            let eps = cfg.schedule.eval_epsilon;
            let seed = 7_000_000 + cfg.seed;
            let learned = train::evaluate(&mut trainer.env, &trainer.agent, n, eps, seed).map_err(report)?;
            let random = train::evaluate(&mut trainer.env, &trainer.agent, n, 1.0, seed).map_err(report)?;
            let ((lm, ls), (rm, rs)) = (mean_std(&learned), mean_std(&random));
            writeln!(
                out,
                "final goals per episode: {lm:.2} ± {ls:.2} (policy, ε = {eps}) vs {rm:.2} ± {rs:.2} (random), {n} episodes; \
                 training cycle {}: {:.2} at ε = {:.3}; {} env steps, {} updates, {:.0} s; run directory {}",
                m.cycle,
                m.goals_per_episode,
                m.epsilon,
                m.env_steps,
                m.updates,
                m.wall_s,
                dir.display()
            )
            .into_diagnostic()?
        }
        None => writeln!(out, "nothing to do: all {} cycles are done in {}", cfg.schedule.cycles, dir.display())
            .into_diagnostic()?,
    }
    Ok(())
}

/// Runs `hal eval …`.
pub fn eval(cmd: EvalCommand, out: &mut impl Write) -> Result<()> {
    use super::cli_crafting as cc;
    use super::crafting::CraftAgent;
    use crate::crafting::WorldKind::Crafting;
    let args = match cmd {
        EvalCommand::Low(a) if a.world == Crafting => {
            let mut push = vec![("--backend", a.backend.is_some()), ("--steps-per-goal", a.steps_per_goal.is_some())];
            #[cfg(feature = "rerun")]
            push.push(("--rerun", a.rerun.is_some()));
            cc::refuse_push_flags("hal eval low", &push)?;
            let o = cc::CraftEvalOpts {
                checkpoint: Some(a.checkpoint),
                episodes: a.episodes as u64,
                epsilon: a.epsilon,
                seed: a.seed,
                random: false,
                task: None,
                open: false,
                failures: 0,
                device: a.device,
            };
            return cc::eval(CraftAgent::Low, &o, out);
        }
        EvalCommand::High(a) if a.world == Crafting => return eval_crafting_task(CraftAgent::High, a, out),
        EvalCommand::Flat(a) if a.world == Crafting => return eval_crafting_task(CraftAgent::Flat, a, out),
        EvalCommand::Low(args) => args,
        EvalCommand::High(args) => return super::cli_task::eval_task(super::high::AgentKind::High, &args, out),
        EvalCommand::Flat(args) => return super::cli_task::eval_task(super::high::AgentKind::Flat, &args, out),
    };
    let dir: &Path = if args.checkpoint.join("state.json").exists() {
        args.checkpoint.parent().ok_or_else(|| miette!("{} has no parent run directory", args.checkpoint.display()))?
    } else {
        &args.checkpoint
    };
    let cfg_path = dir.join("config.toml");
    if !cfg_path.exists() {
        return Err(miette!("{} is not a run directory (no config.toml)", dir.display()));
    }
    let (mut cfg, legacy) = LowConfig::load_frozen(&cfg_path).map_err(report)?;
    if legacy {
        eprintln!("{LEGACY_NOTE}");
    }
    if let Some(b) = args.backend {
        cfg.backend = b;
    }
    if !(0.0..=1.0).contains(&args.epsilon) {
        return Err(miette!("--epsilon {} must be in [0, 1]", args.epsilon));
    }
    if let Some(n) = args.steps_per_goal {
        cfg.env.steps_per_goal = if n == 0 { u32::MAX } else { n };
    }
    tch::set_num_threads(cfg.threads);
    let setup = Setup::new(&cfg).map_err(report)?;
    let (pool, texts) = setup.part(args.split);
    let mut env = lenv::make_env(&cfg, &setup, args.split).map_err(report)?;
    let mut agent = lenv::make_agent(&cfg, &setup, env.features(), None).map_err(report)?;
    agent.to_device(resolve(args.device)?);
    let ck =
        Trainer::<lenv::AnyEnv>::checkpoint_dir(dir).ok_or_else(|| miette!("{} holds no checkpoint", dir.display()))?;
    agent.load(&ck).into_diagnostic()?;
    agent.restrict_texts(texts);
    let t = std::time::Instant::now();
    #[cfg(feature = "rerun")]
    let g = match &args.rerun {
        Some(path) => {
            let mut log = crate::viz::RerunLogger::save(path).map_err(miette::Report::new)?;
            log.send_rollout_blueprint().map_err(miette::Report::new)?;
            let g = match &mut env {
                lenv::AnyEnv::Kinematic(e) => evaluate_recorded(&mut e.env, &setup, &agent, &args, &mut log)?,
                lenv::AnyEnv::Rapier(e) => evaluate_recorded(&mut e.env, &setup, &agent, &args, &mut log)?,
            };
            writeln!(out, "recorded {} episodes to {}", args.episodes, path.display()).into_diagnostic()?;
            g
        }
        None => train::evaluate(&mut env, &agent, args.episodes, args.epsilon, args.seed).map_err(report)?,
    };
    #[cfg(not(feature = "rerun"))]
    let g = train::evaluate(&mut env, &agent, args.episodes, args.epsilon, args.seed).map_err(report)?;
    let (m, s) = mean_std(&g);
    writeln!(
        out,
        "goals per episode: {m:.2} ± {s:.2} over {} episodes ({:?} instructions: {} meanings; ε = {}; backend {:?}; {}; {:.1} s)",
        args.episodes,
        args.split,
        pool.len(),
        args.epsilon,
        cfg.backend,
        match cfg.env.steps_per_goal {
            n if n >= cfg.env.max_steps => "a goal renewed only when reached".to_string(),
            n => format!("a goal renewed when reached or after {n} steps"),
        },
        t.elapsed().as_secs_f64()
    )
    .into_diagnostic()
}

/// [`train::evaluate`] through [`crate::rollout::run_with`], logging every
/// step. The agent draws from the stream `train::evaluate` uses and the
/// episodes have the same seeds, so the actions and figures are the same.
#[cfg(feature = "rerun")]
fn evaluate_recorded<B: hal_physics::Backend>(
    env: &mut crate::env::LowLevelEnv<B>,
    setup: &Setup,
    agent: &super::ddqn::Agent,
    args: &EvalLowArgs,
    log: &mut dyn crate::viz::Logger,
) -> Result<Vec<f64>> {
    let mut rng = train::cycle_rng(args.seed, 3, 0);
    let n = env.num_actions();
    let mut rec = crate::rollout::Recorder::new(env, log);
    let summaries = crate::rollout::run_with(
        env,
        |env, _| {
            let goal = env.goal().unwrap_or(0) as u32;
            // an image run reads the frame, as training does (super::env, module docs)
            let frame: Option<Vec<f32>> = match (&agent.online, &env.observation().image) {
                (super::qnet::LowNet::Image(_), Some(img)) => Some(lenv::frame_state(img)),
                _ => None,
            };
            let state = frame.as_deref().unwrap_or(&env.observation().state);
            Some(match env.goal_instruction() {
                Some(i) => agent.act_texts(state, &[goal], &[setup.flat_of[i] as u32], n, args.epsilon, &mut rng)[0],
                None => agent.act_with(state, &[goal], n, args.epsilon, &mut rng)[0],
            })
        },
        args.episodes as u64,
        args.seed,
        None,
        |e| rec.observe(e).map_err(miette::Report::new),
    )?;
    rec.flush().map_err(miette::Report::new)?;
    Ok(summaries.iter().map(|s| f64::from(s.goals)).collect())
}
