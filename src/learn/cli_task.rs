//! `hal train high|flat` and `hal eval high|flat`: run directories, atomic
//! checkpoints, resume after a kill, metrics CSV, PNG/SVG curves and a
//! progress bar, as `hal train low` has them.

use super::env::BackendKind;
use super::high::{make_task_env, make_trainer, run_dir, AgentKind, TaskPreset, TaskRunConfig};
use super::offpolicy::{
    append_task_metrics, evaluate, evaluate_random, summarize, truncate_task_metrics, EpisodeResult, TaskTrainer,
};
use super::train::TrainError;
use crate::env::high::TaskEnv;
use crate::world::Setting;
use clap::Args;
use miette::{miette, IntoDiagnostic, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `hal train high` and `hal train flat`.
#[derive(Debug, Args)]
pub struct TrainTaskArgs {
    /// the task: a shipped name (`hal task list`) or a task file
    #[arg(long)]
    pub task: Option<String>,
    /// run directory of the frozen low level (`hal train low`); `hal train high` only
    #[arg(long)]
    pub low: Option<PathBuf>,
    /// standard (5 spheres) or diverse (5 of 15 kinds): the task must be set in
    /// it; without --task, the setting's first ordering task (object_ordering,
    /// color_ordering)
    #[arg(long)]
    pub setting: Option<Setting>,
    /// configuration file (TOML; e.g. configs/high_paper.toml)
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// a named schedule applied over the configuration
    #[arg(long, value_enum)]
    pub preset: Option<TaskPreset>,
    /// physics backend
    #[arg(long, value_enum)]
    pub backend: Option<BackendKind>,
    /// seed
    #[arg(long)]
    pub seed: Option<u64>,
    /// total agent steps (overrides the schedule; high-level steps for HAL, pushes for flat)
    #[arg(long)]
    pub steps: Option<u64>,
    /// run directory (default runs/<name>__<seed>__<time>); an existing run there is resumed
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// no progress bar (one line per metrics row instead)
    #[arg(long)]
    pub quiet: bool,
}

/// Arguments of `hal eval high` and `hal eval flat`.
#[derive(Debug, Args)]
pub struct EvalTaskArgs {
    /// a run directory of `hal train high|flat` (or its checkpoint/)
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// episodes
    #[arg(long, default_value_t = 100)]
    pub episodes: u64,
    /// ε of the policy (0.05, as DQN's evaluations use: a greedy policy in a
    /// deterministic world can repeat an instruction that no longer changes the scene)
    #[arg(long, default_value_t = 0.05)]
    pub epsilon: f64,
    /// the random baseline: uniform actions (random instructions, or random pushes)
    #[arg(long)]
    pub random: bool,
    /// for --random without a checkpoint: the task
    #[arg(long)]
    pub task: Option<String>,
    /// for --random without a checkpoint (HAL): the low level's run directory
    #[arg(long)]
    pub low: Option<PathBuf>,
    /// seed of the first episode
    #[arg(long, default_value_t = 1_000_000)]
    pub seed: u64,
    /// physics backend (default: the run's, or rapier)
    #[arg(long, value_enum)]
    pub backend: Option<BackendKind>,
}

fn report(e: TrainError) -> miette::Report {
    miette::Report::new(e)
}

/// The configuration of a run: the frozen one of a resumed run, else the
/// defaults or `--config`, with the preset and the flags applied.
fn run_config(agent: AgentKind, args: &TrainTaskArgs, resume: Option<&Path>) -> Result<TaskRunConfig> {
    if let Some(dir) = resume {
        let mut c = TaskRunConfig::load(&dir.join("config.toml")).map_err(report)?;
        if let Some(s) = args.steps {
            c.schedule.total_steps = s;
        }
        return Ok(c);
    }
    let mut c = match &args.config {
        Some(p) => TaskRunConfig::load(p).map_err(report)?,
        None => TaskRunConfig { name: agent.to_string(), agent, ..TaskRunConfig::default() },
    };
    if c.agent != agent {
        return Err(miette!("the configuration is for agent = {}, but this is `hal train {agent}`", c.agent));
    }
    if let Some(p) = args.preset {
        c.apply_preset(p);
    }
    if let Some(t) = &args.task {
        c.task = t.clone();
    } else if let Some(setting) = args.setting {
        if c.load_task().map_err(report)?.setting != setting {
            c.task = match setting {
                Setting::Standard => "object_ordering",
                Setting::Diverse => "color_ordering",
            }
            .into();
        }
    }
    if let Some(l) = &args.low {
        if agent == AgentKind::Flat {
            return Err(miette!("--low is for `hal train high`; the flat agent acts on pushes itself"));
        }
        c.low = l.display().to_string();
    }
    if let Some(b) = args.backend {
        c.backend = b;
    }
    if let Some(s) = args.seed {
        c.seed = s;
    }
    if let Some(s) = args.steps {
        c.schedule.total_steps = s;
    }
    let task = c.load_task().map_err(report)?;
    if let Some(setting) = args.setting.filter(|&s| s != task.setting) {
        return Err(miette!(
            "the task {} is set in the {} setting, not in the {setting} one (--setting)",
            task.name,
            task.setting
        ));
    }
    c.name = format!("{}_{}", c.name, task.name);
    Ok(c)
}

/// Runs `hal train high` or `hal train flat`.
pub fn train_task(agent: AgentKind, args: &TrainTaskArgs, out: &mut impl Write) -> Result<()> {
    let resume = args
        .out
        .as_ref()
        .filter(|d| TaskTrainer::<super::high::AnyTaskEnv, super::offpolicy::Mlp>::checkpoint_dir(d).is_some())
        .cloned();
    let cfg = run_config(agent, args, resume.as_deref())?;
    if resume.is_some() {
        writeln!(
            out,
            "resuming {} (its frozen config.toml; flags other than --steps are ignored)",
            args.out.as_ref().expect("resume has --out").display()
        )
        .into_diagnostic()?;
    }
    cfg.validate().map_err(report)?;
    tch::set_num_threads(cfg.threads);
    let dir = match &args.out {
        Some(d) => d.clone(),
        None => PathBuf::from("runs").join(format!("{}__{}__{}", cfg.name, cfg.seed, super::cli::timestamp())),
    };
    // the environment and learner first: a bad task, low level or setting
    // leaves no run directory behind
    let mut trainer = make_trainer(&cfg).map_err(report)?;
    std::fs::create_dir_all(&dir).into_diagnostic().map_err(|e| e.wrap_err(format!("creating {}", dir.display())))?;
    if resume.is_none() {
        let p = dir.join("config.toml");
        std::fs::write(&p, cfg.to_toml())
            .into_diagnostic()
            .map_err(|e| e.wrap_err(format!("writing {}", p.display())))?;
    }
    if cfg.schedule.eval_every > 0 && cfg.schedule.eval_episodes > 0 {
        trainer.eval_env = Some(make_task_env(&cfg).map_err(report)?);
    }
    let metrics = dir.join("metrics.csv");
    if resume.is_some() {
        trainer.load_checkpoint(&dir).map_err(report)?;
        truncate_task_metrics(&metrics, trainer.state.rows).map_err(report)?;
    }
    let task = trainer.env.task().clone();
    writeln!(
        out,
        "run {}: agent {agent}, task {} ({} constraints, {} parts), backend {:?}, {} actions, state {} numbers, {}{}",
        dir.display(),
        task.name,
        task.constraints.len(),
        task.parts(trainer.env.scene().len()),
        cfg.backend,
        trainer.env.num_actions(),
        trainer.env.state_width(),
        match agent {
            AgentKind::High => format!("T′ = {}, low level {}", cfg.high.steps_per_instruction, cfg.low),
            AgentKind::Flat => format!("{} pushes per episode", cfg.high.max_steps * cfg.high.steps_per_instruction),
        },
        if cfg.replay.prioritized { ", prioritized replay" } else { "" }
    )
    .into_diagnostic()?;
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(cfg.schedule.total_steps)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} steps [{elapsed_precise}<{eta_precise}] {msg}")
            .expect("a valid template"),
    );
    bar.set_position(trainer.state.steps);
    let rows_per_ck = cfg.schedule.checkpoint_every.div_ceil(cfg.schedule.log_every).max(1);
    let mut last = None;
    while !trainer.finished() {
        let (mut succ, mut n) = (0u64, 0u64);
        let m = trainer
            .run_row(|r: &EpisodeResult| {
                succ += r.success as u64;
                n += 1;
                bar.inc(r.steps);
                bar.set_message(format!("success {:.0} %", 100.0 * succ as f64 / n as f64));
            })
            .map_err(report)?;
        append_task_metrics(&metrics, &m).map_err(report)?;
        let line = format!(
            "row {:>4}  episodes {:>6}  low steps {:>9}  success {:>5.1} %  return {:>7.1}  eval {:>5.1} %  ε {:.3}  loss {:.4}  Q {:.2}  {:.0} steps/s",
            m.row, m.episodes, m.low_steps, 100.0 * m.success_rate, m.ret, 100.0 * m.eval_success_rate, m.epsilon, m.loss, m.q_mean, m.steps_per_s
        );
        if args.quiet {
            writeln!(out, "{line}").into_diagnostic()?;
            out.flush().into_diagnostic()?;
        } else {
            bar.println(line);
        }
        if trainer.state.rows.is_multiple_of(rows_per_ck) || trainer.finished() {
            trainer.save_checkpoint(&dir).map_err(report)?;
            let title = format!("{}: {agent} on {}, seed {}", cfg.name, task.name, cfg.seed);
            write_task_curves(&metrics, &dir, &title).map_err(report)?;
        }
        last = Some(m);
    }
    bar.finish_and_clear();
    match last {
        Some(m) => {
            let n = 20;
            let seed = 7_000_000 + cfg.seed;
            let learned =
                evaluate(&mut trainer.env, &trainer.learner, n, cfg.schedule.eval_epsilon, seed).map_err(report)?;
            let random = evaluate_random(&mut trainer.env, n, seed).map_err(report)?;
            let ((ls, lr), (rs, rr)) = (summarize(&learned), summarize(&random));
            writeln!(
                out,
                "final: success {:.0} %, return {lr:.1} (greedy policy) vs success {:.0} %, return {rr:.1} (uniform random actions), {n} episodes; \
                 {} episodes, {} agent steps, {} low-level steps, {} updates, {:.0} s; run directory {}",
                100.0 * ls,
                100.0 * rs,
                m.episodes,
                m.steps,
                m.low_steps,
                m.updates,
                m.wall_s,
                dir.display()
            )
            .into_diagnostic()?;
        }
        None => writeln!(out, "nothing to do: all {} steps are done in {}", cfg.schedule.total_steps, dir.display())
            .into_diagnostic()?,
    }
    Ok(())
}

/// The frozen configuration and directory of a `hal train high|flat` run
/// (given as the run or its checkpoint/).
fn load_run(p: &Path) -> Result<(TaskRunConfig, PathBuf)> {
    let dir = run_dir(p);
    let cp = dir.join("config.toml");
    if !cp.exists() {
        return Err(miette!("{} is not a run directory of `hal train high|flat` (no config.toml)", dir.display()));
    }
    Ok((TaskRunConfig::load(&cp).map_err(report)?, dir))
}

/// Runs `hal eval high` or `hal eval flat`.
pub fn eval_task(agent: AgentKind, args: &EvalTaskArgs, out: &mut impl Write) -> Result<()> {
    if !(0.0..=1.0).contains(&args.epsilon) {
        return Err(miette!("--epsilon {} must be in [0, 1]", args.epsilon));
    }
    let (mut cfg, dir) = match &args.checkpoint {
        Some(p) => {
            let (cfg, dir) = load_run(p)?;
            (cfg, Some(dir))
        }
        None if args.random => {
            let task = args.task.clone().ok_or_else(|| miette!("--random without --checkpoint needs --task"))?;
            let low = match agent {
                AgentKind::High => args
                    .low
                    .as_ref()
                    .ok_or_else(|| {
                        miette!(
                            "`hal eval high --random` without --checkpoint needs --low (the low level's run directory)"
                        )
                    })?
                    .display()
                    .to_string(),
                AgentKind::Flat => String::new(),
            };
            (TaskRunConfig { agent, task, low, ..TaskRunConfig::default() }, None)
        }
        None => return Err(miette!("give --checkpoint (a trained run), or --random with --task")),
    };
    if cfg.agent != agent {
        return Err(miette!(
            "{} is a `hal train {}` run, not `{agent}`",
            args.checkpoint.as_ref().map_or(String::new(), |p| p.display().to_string()),
            cfg.agent
        ));
    }
    if let Some(b) = args.backend {
        cfg.backend = b;
    }
    tch::set_num_threads(cfg.threads);
    let t = std::time::Instant::now();
    let mut trainer = make_trainer(&cfg).map_err(report)?;
    let (what, results) = if args.random {
        ("uniform random actions", evaluate_random(&mut trainer.env, args.episodes, args.seed).map_err(report)?)
    } else {
        let dir = dir.expect("a checkpoint without --random");
        trainer.load_checkpoint(&dir).map_err(report)?;
        (
            "the trained policy",
            evaluate(&mut trainer.env, &trainer.learner, args.episodes, args.epsilon, args.seed).map_err(report)?,
        )
    };
    let (s, r) = summarize(&results);
    let lows: f64 = results.iter().map(|e| e.low_steps as f64).sum::<f64>() / results.len().max(1) as f64;
    let ret_sd = {
        let v: Vec<f64> = results.iter().map(|e| e.ret).collect();
        super::train::mean_std(&v).1
    };
    let steps: u64 = results.iter().map(|e| e.steps).sum();
    let held = match agent {
        AgentKind::High => format!(
            "; the low level reached {:.1} % of the instructions",
            100.0 * results.iter().map(|e| e.instructions_held).sum::<u64>() as f64 / steps.max(1) as f64
        ),
        AgentKind::Flat => String::new(),
    };
    writeln!(
        out,
        "success rate {:.1} % ({} of {} episodes), mean return {r:.1} ± {ret_sd:.1}, {lows:.0} low-level steps per episode{held}; \
         {what}, ε = {}, task {}, backend {:?}, agent {agent} ({:.1} s)",
        100.0 * s,
        results.iter().filter(|e| e.success).count(),
        results.len(),
        if args.random { 1.0 } else { args.epsilon },
        trainer.env.task().name,
        cfg.backend,
        t.elapsed().as_secs_f64()
    )
    .into_diagnostic()
}

/// Writes `learning_curve.png/.svg` (success rate) and `return_curve.png/.svg`
/// of a task run's metrics against low-level environment steps.
pub fn write_task_curves(csv: &Path, dir: &Path, title: &str) -> Result<(), TrainError> {
    use crate::viz::plot::{read_columns, Chart, Series};
    let cols = read_columns(
        csv,
        &["charts/low_steps", "charts/success_rate", "charts/eval_success_rate", "charts/return", "charts/eval_return"],
    )?;
    let pts = |y: &[f64], scale: f64| -> Vec<(f64, f64)> {
        cols[0].iter().copied().zip(y.iter().map(|v| v * scale)).filter(|p| p.1.is_finite()).collect()
    };
    for (file, y_label, train, eval, scale) in [
        ("learning_curve", "success rate (%)", &cols[1], &cols[2], 100.0),
        ("return_curve", "return per episode", &cols[3], &cols[4], 1.0),
    ] {
        let mut series = vec![Series::line("training (ε-greedy)", pts(train, scale))];
        let e = pts(eval, scale);
        if !e.is_empty() {
            series.push(Series::dots("evaluation (greedy)", e));
        }
        let chart = Chart {
            title: title.to_string(),
            x_label: "low-level environment steps".into(),
            y_label: y_label.into(),
            series,
        };
        chart.write(&dir.join(format!("{file}.png")), 720, 440)?;
        chart.write(&dir.join(format!("{file}.svg")), 720, 440)?;
    }
    Ok(())
}

/// What `hal rollout --task …` asks for.
#[derive(Debug, Clone)]
pub struct TaskRollout {
    /// a run of `hal train high|flat`; its agent, task and low level
    pub checkpoint: Option<PathBuf>,
    /// the task (overrides the run's; required without a checkpoint)
    pub task: Option<String>,
    /// for random instructions without a checkpoint: the low level's run directory
    pub low: Option<PathBuf>,
    /// uniform random actions instead of the trained policy
    pub random: bool,
    /// episodes
    pub episodes: u64,
    /// seed of the first episode
    pub seed: u64,
    /// physics backend (default: the run's)
    pub backend: Option<BackendKind>,
}

/// Runs and records task episodes (`hal rollout --task … --policy high|flat|random`) into `log`.
pub fn rollout_task(r: &TaskRollout, log: &mut dyn crate::viz::TaskLogger, out: &mut impl Write) -> Result<()> {
    use super::high::AnyTaskEnv;
    use rand::SeedableRng;
    let (mut cfg, dir) = match &r.checkpoint {
        Some(p) => {
            let (cfg, dir) = load_run(p)?;
            (cfg, Some(dir))
        }
        None if r.random => {
            let low = r.low.as_ref().ok_or_else(|| {
                miette!(
                    "random instructions need the low level: give --low runs/<dir> (or --checkpoint of a trained run)"
                )
            })?;
            (TaskRunConfig { low: low.display().to_string(), ..TaskRunConfig::default() }, None)
        }
        None => {
            return Err(miette!(
                "--task needs --checkpoint (a `hal train high|flat` run), or --policy random with --low"
            ))
        }
    };
    if let Some(t) = &r.task {
        cfg.task = t.clone();
    }
    if let Some(b) = r.backend {
        cfg.backend = b;
    }
    tch::set_num_threads(cfg.threads);
    let mut trainer = make_trainer(&cfg).map_err(report)?;
    if let Some(d) = &dir {
        if !r.random {
            trainer.load_checkpoint(d).map_err(report)?;
        }
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(r.seed);
    let n = trainer.env.num_actions();
    let learner = &trainer.learner;
    let random = r.random;
    let mut choose = |s: &[f32], mask: Option<&[bool]>| {
        if random {
            super::offpolicy::random_action(n, mask, &mut rng)
        } else {
            learner.greedy(s, mask)
        }
    };
    let mut results = Vec::new();
    let mut high_step = 0u64;
    for e in 0..r.episodes {
        let seed = r.seed.wrapping_add(e);
        let ep = match &mut trainer.env {
            AnyTaskEnv::HighKinematic(env) => {
                crate::rollout::record_high_episode(env, e, seed, high_step, &mut choose, log)
            }
            AnyTaskEnv::HighRapier(env) => {
                crate::rollout::record_high_episode(env, e, seed, high_step, &mut choose, log)
            }
            AnyTaskEnv::FlatKinematic(env) => {
                crate::rollout::record_flat_episode(env, e, seed, high_step, &mut choose, log)
            }
            AnyTaskEnv::FlatRapier(env) => {
                crate::rollout::record_flat_episode(env, e, seed, high_step, &mut choose, log)
            }
        }
        .map_err(miette::Report::new)?;
        high_step += u64::from(ep.steps);
        writeln!(
            out,
            "episode {e} (seed {seed}): {} after {} steps ({} low-level), return {:.0}",
            if ep.success { "success" } else { "no success" },
            ep.steps,
            ep.low_steps,
            ep.ret
        )
        .into_diagnostic()?;
        results.push(ep);
    }
    log.flush().map_err(miette::Report::new)?;
    let s = results.iter().filter(|e| e.success).count();
    writeln!(
        out,
        "{} on {}: success in {s} of {} episodes, mean return {:.1}",
        if random { "random actions".to_string() } else { format!("the trained {} agent", cfg.agent) },
        trainer.env.task().name,
        results.len(),
        results.iter().map(|e| e.ret).sum::<f64>() / results.len().max(1) as f64
    )
    .into_diagnostic()
}
