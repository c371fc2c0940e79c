//! `hal train high|flat` and `hal eval high|flat`: run directories, atomic
//! checkpoints, resume after a kill, metrics CSV, PNG/SVG curves and a
//! progress bar, as `hal train low` has them.

use super::env::BackendKind;
use super::grounded::TaskQ;
use super::high::{
    make_sac_trainer, make_sentence_env, make_task_env, make_trainer, run_dir, AgentKind, Algo, AnyTaskEnv, LowKind,
    TaskPreset, TaskRunConfig,
};
use super::offpolicy::{
    append_task_metrics, evaluate, evaluate_random, summarize, truncate_task_metrics, BestCheck, DqnLearner,
    EpisodeResult, EpisodeTrace, TaskTrainer, Tracing,
};
use super::sac::{
    append_sac_metrics, evaluate_random_latents, evaluate_sac, AnySentenceEnv, LatentTaskEnv, SacTrainer,
};
use super::train::TrainError;
use crate::env::high::{PushTaskEnv, TaskEnv, TaskStep};
use crate::task::Check;
use crate::world::Setting;
use clap::Args;
use miette::{miette, IntoDiagnostic, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `hal train high` and `hal train flat`.
#[derive(Debug, Args)]
pub struct TrainTaskArgs {
    /// the world: push (the CLEVR table) or crafting (a task of policy sketches: --task gem)
    #[arg(long, value_enum, default_value = "push")]
    pub world: crate::crafting::WorldKind,
    /// the task: a shipped name (`hal task list`) or a task file
    #[arg(long)]
    pub task: Option<String>,
    /// run directory of the frozen low level (`hal train low`); `hal train high` only
    #[arg(long)]
    pub low: Option<PathBuf>,
    /// who carries out the instructions: learned (the network of --low) or oracle (the
    /// scripted oracle over --low's instruction set, a diagnostic); `hal train high` only
    #[arg(long, value_enum)]
    pub low_policy: Option<LowKind>,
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
    /// HAL's learner: dqn (over the instructions of I) or sac (over the latents of --generator)
    #[arg(long, value_enum)]
    pub algo: Option<Algo>,
    /// run directory of a trained sentence generator (`hal train generator`); with --algo sac
    #[arg(long)]
    pub generator: Option<PathBuf>,
    /// where the networks run: cpu, cuda (an error without a CUDA device) or auto
    #[arg(long, value_enum, default_value = "cpu")]
    pub device: super::device::DeviceChoice,
}

/// Arguments of `hal eval high` and `hal eval flat`.
#[derive(Debug, Args)]
pub struct EvalTaskArgs {
    /// the world: push, or crafting
    #[arg(long, value_enum, default_value = "push")]
    pub world: crate::crafting::WorldKind,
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
    /// crafting, with --random on the high level: draw among the modules Ω offers
    #[arg(long)]
    pub open: bool,
    /// for --random without a checkpoint: the task
    #[arg(long)]
    pub task: Option<String>,
    /// for --random without a checkpoint (HAL): the low level's run directory
    #[arg(long)]
    pub low: Option<PathBuf>,
    /// HAL: who carries out the instructions (default: the run's `low_policy`, else
    /// learned): learned, or oracle (the scripted oracle over the low level's instructions)
    #[arg(long, value_enum)]
    pub low_policy: Option<LowKind>,
    /// seed of the first episode
    #[arg(long, default_value_t = 1_000_000)]
    pub seed: u64,
    /// HAL: ε of the frozen low level (default: the run's `low_epsilon`). A greedy low
    /// level in a deterministic world repeats a push that fails, and the high level may
    /// repeat its instruction (`--failures` shows it); a little noise lets it out
    #[arg(long, value_name = "EPSILON")]
    pub low_epsilon: Option<f64>,
    /// physics backend (default: the run's, or rapier)
    #[arg(long, value_enum)]
    pub backend: Option<BackendKind>,
    /// print up to N of the failed episodes, step by step: the instructions (modules) or
    /// actions chosen, whether each was met, and at the end the constraints that did not
    /// hold (push world) or what was held (crafting)
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub failures: u64,
    /// where the networks run: cpu, cuda (an error without a CUDA device) or auto
    #[arg(long, value_enum, default_value = "cpu")]
    pub device: super::device::DeviceChoice,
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
    if let Some(a) = args.algo {
        c.algo = a;
    }
    if let Some(g) = &args.generator {
        c.generator = g.display().to_string();
    }
    if agent == AgentKind::Flat && (args.algo.is_some() || args.generator.is_some()) {
        return Err(miette!(
            "--algo and --generator are for `hal train high`; the flat agent is a double DQN on pushes"
        ));
    }
    if let Some(l) = &args.low {
        if agent == AgentKind::Flat {
            return Err(miette!("--low is for `hal train high`; the flat agent acts on pushes itself"));
        }
        c.low = l.display().to_string();
    }
    if let Some(k) = args.low_policy {
        if agent == AgentKind::Flat {
            return Err(miette!("--low-policy is for `hal train high`; the flat agent acts on pushes itself"));
        }
        c.low_policy = k;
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

/// What the row loop of `hal train high|flat` needs of a trainer: the
/// double DQN ([`TaskTrainer`]) and SAC over the generator ([`SacTrainer`]).
trait RowRun {
    /// the run's first line: what is trained on what
    fn describe(&self, cfg: &TaskRunConfig) -> String;
    fn finished(&self) -> bool;
    /// steps, rows and totals so far
    fn progress(&self) -> &super::offpolicy::TaskRunState;
    /// one metrics row, appended to `metrics`
    fn row(&mut self, metrics: &Path, on_episode: &mut dyn FnMut(&EpisodeResult)) -> Result<RowOut, TrainError>;
    fn save(&self, dir: &Path) -> Result<(), TrainError>;
    /// the policy without its replay, into `dir/checkpoint/` (the run's `best/`)
    fn save_policy(&self, dir: &Path) -> Result<(), TrainError>;
    fn load(&mut self, dir: &Path) -> Result<(), TrainError>;
    /// moves the learner (not the frozen low level, nor the generator: they
    /// act one state at a time, which the CPU does best) to `device`
    fn to_device(&mut self, device: tch::Device);
    /// the closing line: the final policy against uniform random actions
    fn summary(&mut self, cfg: &TaskRunConfig, dir: &Path) -> Result<String, TrainError>;
}

/// What a metrics row reports to the row loop.
struct RowOut {
    /// the progress line
    line: String,
    /// the greedy check's success rate and mean return, when one ran
    check: Option<(f64, f64)>,
}

/// The check of a row, when one ran (its figures are NaN otherwise).
fn check_of(success_rate: f64, ret: f64) -> Option<(f64, f64)> {
    (!success_rate.is_nan()).then_some((success_rate, ret))
}

fn totals(s: &super::offpolicy::TaskRunState, dir: &Path) -> String {
    format!(
        "{} episodes, {} agent steps, {} low-level steps, {} updates, {:.0} s; run directory {}",
        s.episodes,
        s.steps,
        s.low_steps,
        s.updates,
        s.wall_s,
        dir.display()
    )
}

impl RowRun for TaskTrainer<AnyTaskEnv, TaskQ> {
    fn describe(&self, cfg: &TaskRunConfig) -> String {
        let task = self.env.task();
        format!(
            "agent {}, task {} ({} constraints, {} parts), backend {:?}, {} actions, state {} numbers, {}{}",
            cfg.agent,
            task.name,
            task.constraints.len(),
            task.parts(self.env.scene().len()),
            cfg.backend,
            self.env.num_actions(),
            self.env.state_width(),
            match cfg.agent {
                AgentKind::High => match cfg.low_policy {
                    LowKind::Learned => format!("T′ = {}, low level {}", cfg.high.steps_per_instruction, cfg.low),
                    LowKind::Oracle => format!(
                        "T′ = {}, low level the scripted oracle over the instructions of {}",
                        cfg.high.steps_per_instruction, cfg.low
                    ),
                },
                AgentKind::Flat =>
                    format!("{} pushes per episode", cfg.high.max_steps * cfg.high.steps_per_instruction),
            },
            if cfg.replay.prioritized { ", prioritized replay" } else { "" }
        )
    }
    fn finished(&self) -> bool {
        TaskTrainer::finished(self)
    }
    fn progress(&self) -> &super::offpolicy::TaskRunState {
        &self.state
    }
    fn row(&mut self, metrics: &Path, on_episode: &mut dyn FnMut(&EpisodeResult)) -> Result<RowOut, TrainError> {
        let m = self.run_row(on_episode)?;
        append_task_metrics(metrics, &m)?;
        let line = format!(
            "row {:>4}  episodes {:>6}  low steps {:>9}  success {:>5.1} %  return {:>7.1}  eval {:>5.1} %  ε {:.3}  loss {:.4}  Q {:.2}  {:.0} steps/s",
            m.row, m.episodes, m.low_steps, 100.0 * m.success_rate, m.ret, 100.0 * m.eval_success_rate, m.epsilon, m.loss, m.q_mean, m.steps_per_s
        );
        Ok(RowOut { line, check: check_of(m.eval_success_rate, m.eval_return) })
    }
    fn save(&self, dir: &Path) -> Result<(), TrainError> {
        self.save_checkpoint(dir)
    }
    fn save_policy(&self, dir: &Path) -> Result<(), TrainError> {
        TaskTrainer::save_policy(self, dir)
    }
    fn load(&mut self, dir: &Path) -> Result<(), TrainError> {
        self.load_checkpoint(dir)
    }
    fn to_device(&mut self, device: tch::Device) {
        self.learner.to_device(device);
    }
    fn summary(&mut self, cfg: &TaskRunConfig, dir: &Path) -> Result<String, TrainError> {
        let (n, seed) = (20, 7_000_000 + cfg.seed);
        let learned = evaluate(&mut self.env, &self.learner, n, cfg.schedule.eval_epsilon, seed)?;
        let random = evaluate_random(&mut self.env, n, seed)?;
        let ((ls, lr), (rs, rr)) = (summarize(&learned), summarize(&random));
        Ok(format!(
            "final: success {:.0} %, return {lr:.1} (greedy policy) vs success {:.0} %, return {rr:.1} (uniform random actions), {n} episodes; {}",
            100.0 * ls,
            100.0 * rs,
            totals(&self.state, dir)
        ))
    }
}

impl RowRun for SacTrainer<AnySentenceEnv> {
    fn describe(&self, cfg: &TaskRunConfig) -> String {
        let task = self.env.task();
        format!(
            "agent high (SAC over the sentence generator {}), task {} ({} constraints, {} parts), backend {:?}, \
             actions in [−1, 1]^{}, state {} numbers, T′ = {}, low level {}, uniform replay",
            cfg.generator,
            task.name,
            task.constraints.len(),
            task.parts(self.env.scene().len()),
            cfg.backend,
            self.env.action_dim(),
            self.env.state_width(),
            cfg.high.steps_per_instruction,
            cfg.low
        )
    }
    fn finished(&self) -> bool {
        SacTrainer::finished(self)
    }
    fn progress(&self) -> &super::offpolicy::TaskRunState {
        &self.state
    }
    fn row(&mut self, metrics: &Path, on_episode: &mut dyn FnMut(&EpisodeResult)) -> Result<RowOut, TrainError> {
        let m = self.run_row(on_episode)?;
        append_sac_metrics(metrics, &m)?;
        let line = format!(
            "row {:>4}  episodes {:>6}  low steps {:>9}  success {:>5.1} %  return {:>7.1}  eval {:>5.1} %  goals {:>5.1} % ({} kinds)  α {:.4}  H {:.2}  critic {:.4}  Q {:.2}  {:.0} steps/s",
            m.row, m.episodes, m.low_steps, 100.0 * m.success_rate, m.ret, 100.0 * m.eval_success_rate, 100.0 * m.goal_rate, m.meanings, m.alpha, m.entropy, m.critic_loss, m.q_mean, m.steps_per_s
        );
        Ok(RowOut { line, check: check_of(m.eval_success_rate, m.eval_return) })
    }
    fn save(&self, dir: &Path) -> Result<(), TrainError> {
        self.save_checkpoint(dir)
    }
    fn save_policy(&self, dir: &Path) -> Result<(), TrainError> {
        SacTrainer::save_policy(self, dir)
    }
    fn load(&mut self, dir: &Path) -> Result<(), TrainError> {
        self.load_checkpoint(dir)
    }
    fn to_device(&mut self, device: tch::Device) {
        self.agent.to_device(device);
    }
    fn summary(&mut self, cfg: &TaskRunConfig, dir: &Path) -> Result<String, TrainError> {
        let (n, seed) = (20, 7_000_000 + cfg.seed);
        let (learned, lc) = evaluate_sac(&mut self.env, &self.agent, n, seed)?;
        let (random, rc) = evaluate_random_latents(&mut self.env, n, seed)?;
        let ((ls, lr), (rs, rr)) = (summarize(&learned), summarize(&random));
        Ok(format!(
            "final: success {:.0} %, return {lr:.1}, {:.0} % of steps name an instruction (deterministic policy) vs \
             success {:.0} %, return {rr:.1}, {:.0} % (uniform random latents), {n} episodes; {}",
            100.0 * ls,
            100.0 * lc.goal_rate(),
            100.0 * rs,
            100.0 * rc.goal_rate(),
            totals(&self.state, dir)
        ))
    }
}

/// Runs `hal train high` or `hal train flat`.
pub fn train_task(agent: AgentKind, args: &TrainTaskArgs, out: &mut impl Write) -> Result<()> {
    let device = super::cli::resolve(args.device)?;
    let resume = args.out.as_ref().filter(|d| super::train::find_checkpoint(d).is_some()).cloned();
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
    // the environment and learner first: a bad task, low level, generator or
    // setting leaves no run directory behind
    let evaluating = cfg.schedule.eval_every > 0 && cfg.schedule.eval_episodes > 0;
    let mut trainer: Box<dyn RowRun> = match cfg.algo {
        Algo::Sac if agent == AgentKind::High => {
            let mut t = make_sac_trainer(&cfg).map_err(report)?;
            if evaluating {
                t.eval_env = Some(make_sentence_env(&cfg).map_err(report)?);
            }
            Box::new(t)
        }
        _ => {
            let mut t = make_trainer(&cfg).map_err(report)?;
            if evaluating {
                t.eval_env = Some(make_task_env(&cfg).map_err(report)?);
            }
            Box::new(t)
        }
    };
    trainer.to_device(device);
    std::fs::create_dir_all(&dir).into_diagnostic().map_err(|e| e.wrap_err(format!("creating {}", dir.display())))?;
    if resume.is_none() {
        let p = dir.join("config.toml");
        std::fs::write(&p, cfg.to_toml())
            .into_diagnostic()
            .map_err(|e| e.wrap_err(format!("writing {}", p.display())))?;
    }
    let metrics = dir.join("metrics.csv");
    if resume.is_some() {
        trainer.load(&dir).map_err(report)?;
        truncate_task_metrics(&metrics, trainer.progress().rows).map_err(report)?;
    }
    writeln!(out, "run {}: {}, device {}", dir.display(), trainer.describe(&cfg), super::device::name(device))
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
    bar.set_position(trainer.progress().steps);
    let rows_per_ck = cfg.schedule.checkpoint_every.div_ceil(cfg.schedule.log_every).max(1);
    let task_name = cfg.load_task().map_err(report)?.name;
    let mut trained = false;
    let mut best = BestCheck::read(&dir);
    while !trainer.finished() {
        let (mut succ, mut n) = (0u64, 0u64);
        let RowOut { line, check } = trainer
            .row(&metrics, &mut |r: &EpisodeResult| {
                succ += r.success as u64;
                n += 1;
                bar.inc(r.steps);
                bar.set_message(format!("success {:.0} %", 100.0 * succ as f64 / n as f64));
            })
            .map_err(report)?;
        if args.quiet {
            writeln!(out, "{line}").into_diagnostic()?;
            out.flush().into_diagnostic()?;
        } else {
            bar.println(line);
        }
        if let Some((success_rate, ret)) = check {
            let p = trainer.progress();
            let row = p.rows - 1;
            let this = BestCheck { row, steps: p.steps, low_steps: p.low_steps, success_rate, ret };
            if this.beats(best.as_ref()) {
                save_best(trainer.as_ref(), &cfg, &dir, &this).map_err(report)?;
                best = Some(this);
            }
        }
        if trainer.progress().rows.is_multiple_of(rows_per_ck) || trainer.finished() {
            trainer.save(&dir).map_err(report)?;
            let what = if cfg.algo == Algo::Sac { "high (SAC)".to_string() } else { agent.to_string() };
            let title = format!("{}: {what} on {task_name}, seed {}", cfg.name, cfg.seed);
            write_task_curves(&metrics, &dir, &title).map_err(report)?;
        }
        trained = true;
    }
    bar.finish_and_clear();
    if trained {
        let line = trainer.summary(&cfg, &dir).map_err(report)?;
        writeln!(out, "{line}").into_diagnostic()?;
        if let Some(b) = best {
            writeln!(
                out,
                "best greedy check: {:.0} %, return {:.1}, at {} agent steps ({} low-level steps), kept in {}",
                100.0 * b.success_rate,
                b.ret,
                b.steps,
                b.low_steps,
                dir.join("best").display()
            )
            .into_diagnostic()?;
        }
    } else {
        writeln!(out, "nothing to do: all {} steps are done in {}", cfg.schedule.total_steps, dir.display())
            .into_diagnostic()?;
    }
    Ok(())
}

/// Keeps `check`'s policy as `dir/best/`, a run directory of its own
/// ([`BestCheck`]): the run's frozen config, the policy, then `best.json`.
fn save_best(trainer: &dyn RowRun, cfg: &TaskRunConfig, dir: &Path, check: &BestCheck) -> Result<(), TrainError> {
    let best = dir.join("best");
    std::fs::create_dir_all(&best).map_err(super::train::io_err(&best))?;
    trainer.save_policy(&best)?;
    let p = best.join("config.toml");
    std::fs::write(&p, cfg.to_toml()).map_err(super::train::io_err(&p))?;
    check.write(&best)
}

/// The frozen configuration and directory of a `hal train high|flat` run
/// (given as the run or its checkpoint/).
fn load_run(p: &Path) -> Result<(TaskRunConfig, PathBuf)> {
    let dir = run_dir(p);
    let cp = dir.join("config.toml");
    if !cp.exists() {
        return Err(miette!("{} is not a run directory of `hal train high|flat` (no config.toml)", dir.display()));
    }
    match TaskRunConfig::load(&cp) {
        Ok(cfg) => Ok((cfg, dir)),
        // a Crafting run read as a push-world one: name the flag, not the first unknown key
        Err(_) if super::crafting::CraftRunConfig::load(&cp).is_ok() => Err(miette!(
            "{} is a Crafting-world run: add --world crafting (its flags --failures, --open and --random work there)",
            dir.display()
        )),
        Err(e) => Err(report(e)),
    }
}

/// Runs `hal eval high` or `hal eval flat`.
pub fn eval_task(agent: AgentKind, args: &EvalTaskArgs, out: &mut impl Write) -> Result<()> {
    if !(0.0..=1.0).contains(&args.epsilon) {
        return Err(miette!("--epsilon {} must be in [0, 1]", args.epsilon));
    }
    if args.open {
        return Err(miette!(
            "--open is the crafting world's (add --world crafting); a push-world run keeps its own mask"
        ));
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
    if let Some(e) = args.low_epsilon {
        if agent != AgentKind::High {
            return Err(miette!("--low-epsilon is HAL's (`hal eval high`): a flat agent has no low level"));
        }
        if !(0.0..=1.0).contains(&e) {
            return Err(miette!("--low-epsilon {e} must be in [0, 1]"));
        }
        cfg.low_epsilon = e;
    }
    if let Some(k) = args.low_policy {
        if agent != AgentKind::High {
            return Err(miette!("--low-policy is HAL's (`hal eval high`): a flat agent has no low level"));
        }
        cfg.low_policy = k;
    }
    tch::set_num_threads(cfg.threads);
    if cfg.algo == Algo::Sac && agent == AgentKind::High {
        if args.failures > 0 {
            return Err(miette!("--failures traces the double-DQN agents; this run is SAC's (algo = \"sac\")"));
        }
        return eval_sac(&cfg, dir.as_deref(), args, out);
    }
    let t = std::time::Instant::now();
    let mut trainer = make_trainer(&cfg).map_err(report)?;
    trainer.learner.to_device(super::cli::resolve(args.device)?);
    let learner = if args.random {
        None
    } else {
        trainer.load_policy(dir.as_deref().expect("a checkpoint without --random")).map_err(report)?;
        Some(&trainer.learner)
    };
    let what = if args.random { "uniform random actions" } else { "the trained policy" };
    // with --failures the traced evaluation gives the figures too: the same episodes, run once
    let (results, traces) = if args.failures > 0 {
        let mut env = Tracing::new(&mut trainer.env, |_: &AnyTaskEnv, s: &TaskStep| s.check.clone());
        let results = run_evaluation(&mut env, learner, args).map_err(report)?;
        (results, env.into_traces())
    } else {
        (run_evaluation(&mut trainer.env, learner, args).map_err(report)?, Vec::new())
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
            "; the {}low level (ε {}) reached {:.1} % of the instructions",
            if cfg.low_policy == LowKind::Oracle { "oracle " } else { "" },
            cfg.low_epsilon,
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
    .into_diagnostic()?;
    if args.failures > 0 {
        write_failures(&trainer.env, &traces, args.failures, out)?;
    }
    Ok(())
}

/// The episodes of `hal eval high|flat` (push world): the policy's at ε
/// `--epsilon`, or uniform random actions without a learner.
fn run_evaluation<E: TaskEnv>(
    env: &mut E,
    learner: Option<&DqnLearner<TaskQ>>,
    args: &EvalTaskArgs,
) -> Result<Vec<EpisodeResult>, TrainError> {
    match learner {
        Some(l) => evaluate(env, l, args.episodes, args.epsilon, args.seed),
        None => evaluate_random(env, args.episodes, args.seed),
    }
}

/// `--failures N` in the push world: each of the first N failed episodes as
/// its actions (instructions for HAL, each marked by whether the low level
/// met it) and the constraints that did not hold at the end.
fn write_failures(env: &AnyTaskEnv, traces: &[EpisodeTrace<Check>], n: u64, out: &mut impl Write) -> Result<()> {
    let failed: Vec<_> = traces.iter().filter(|e| !e.success).collect();
    let shown = failed.len().min(n as usize);
    writeln!(out, "\n{} of {} episodes failed; the first {shown}:", failed.len(), traces.len()).into_diagnostic()?;
    let constraints = &env.task().constraints;
    for e in failed.iter().take(shown) {
        let unmet: Vec<String> = constraints
            .iter()
            .zip(&e.end.parts)
            .filter(|(_, p)| !p.iter().all(|&b| b))
            .map(|(c, p)| match p.len() {
                1 => c.text.clone(),
                k => format!("{} ({} of {k} parts)", c.text, p.iter().filter(|&&b| b).count()),
            })
            .collect();
        writeln!(
            out,
            "seed {} ({} low-level steps): {}\n    at the end {} of {} constraint parts held; unmet: {}",
            e.seed,
            e.low_steps(),
            e.steps_line(|a| format!("\"{}\"", env.action_text(a))),
            e.end.holding(),
            e.end.total(),
            unmet.join("; ")
        )
        .into_diagnostic()?;
    }
    Ok(())
}

/// `hal eval high` of a SAC run: its deterministic policy (tanh μ; `--epsilon`
/// does not apply), or uniform random latents with `--random`.
fn eval_sac(cfg: &TaskRunConfig, dir: Option<&Path>, args: &EvalTaskArgs, out: &mut impl Write) -> Result<()> {
    let t = std::time::Instant::now();
    let mut trainer = make_sac_trainer(cfg).map_err(report)?;
    trainer.agent.to_device(super::cli::resolve(args.device)?);
    let (what, (results, count)) = if args.random {
        ("uniform random latents", evaluate_random_latents(&mut trainer.env, args.episodes, args.seed).map_err(report)?)
    } else {
        let dir = dir.ok_or_else(|| miette!("a SAC run needs --checkpoint"))?;
        trainer.load_agent(dir).map_err(report)?;
        (
            "the trained policy (deterministic)",
            evaluate_sac(&mut trainer.env, &trainer.agent, args.episodes, args.seed).map_err(report)?,
        )
    };
    let (s, r) = summarize(&results);
    let ret_sd = super::train::mean_std(&results.iter().map(|e| e.ret).collect::<Vec<_>>()).1;
    let lows: f64 = results.iter().map(|e| e.low_steps as f64).sum::<f64>() / results.len().max(1) as f64;
    writeln!(
        out,
        "success rate {:.1} % ({} of {} episodes), mean return {r:.1} ± {ret_sd:.1}, {lows:.0} low-level steps per episode; \
         {:.1} % of the steps named an instruction ({} distinct; {:.1} % parsed); {what}, task {}, backend {:?}, \
         agent high, algo sac ({:.1} s)",
        100.0 * s,
        results.iter().filter(|e| e.success).count(),
        results.len(),
        100.0 * count.goal_rate(),
        count.meanings.len(),
        100.0 * count.parsed as f64 / count.steps.max(1) as f64,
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
    if cfg.algo == Algo::Sac && cfg.agent == AgentKind::High {
        return rollout_sac(&cfg, dir.as_deref(), r, log, out);
    }
    let mut trainer = make_trainer(&cfg).map_err(report)?;
    if let Some(d) = &dir {
        if !r.random {
            trainer.load_policy(d).map_err(report)?;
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
    let task = trainer.env.task().name.clone();
    let who = if random { "random actions".to_string() } else { format!("the trained {} agent", cfg.agent) };
    record_episodes(r, &who, &task, log, out, |e, seed, high_step, log| match &mut trainer.env {
        AnyTaskEnv::HighKinematic(env) => {
            crate::rollout::record_high_episode(env, e, seed, high_step, &mut choose, log)
        }
        AnyTaskEnv::HighRapier(env) => crate::rollout::record_high_episode(env, e, seed, high_step, &mut choose, log),
        AnyTaskEnv::FlatKinematic(env) => {
            crate::rollout::record_flat_episode(env, e, seed, high_step, &mut choose, log)
        }
        AnyTaskEnv::FlatRapier(env) => crate::rollout::record_flat_episode(env, e, seed, high_step, &mut choose, log),
    })
}

/// Records `r.episodes` episodes (`record(episode, seed, first high step,
/// log)`), printing a line for each and the total for `who` on `task`.
fn record_episodes(
    r: &TaskRollout,
    who: &str,
    task: &str,
    log: &mut dyn crate::viz::TaskLogger,
    out: &mut impl Write,
    mut record: impl FnMut(
        u64,
        u64,
        u64,
        &mut dyn crate::viz::TaskLogger,
    ) -> Result<crate::rollout::TaskEpisode, crate::rollout::TaskRolloutError>,
) -> Result<()> {
    let mut results = Vec::new();
    let mut high_step = 0u64;
    for e in 0..r.episodes {
        let seed = r.seed.wrapping_add(e);
        let ep = record(e, seed, high_step, log).map_err(miette::Report::new)?;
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
        "{who} on {task}: success in {s} of {} episodes, mean return {:.1}",
        results.len(),
        results.iter().map(|e| e.ret).sum::<f64>() / results.len().max(1) as f64
    )
    .into_diagnostic()
}

/// `hal rollout --task … --policy high` of a SAC run: every high-level step
/// shows the generated sentence, its program (or the grammar's error) and
/// the latent; `--policy random` draws uniform latents.
fn rollout_sac(
    cfg: &TaskRunConfig,
    dir: Option<&Path>,
    r: &TaskRollout,
    log: &mut dyn crate::viz::TaskLogger,
    out: &mut impl Write,
) -> Result<()> {
    use rand::{Rng, SeedableRng};
    let mut trainer = make_sac_trainer(cfg).map_err(report)?;
    if !r.random {
        trainer.load_agent(dir.ok_or_else(|| miette!("a SAC run needs --checkpoint"))?).map_err(report)?;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(r.seed);
    let agent = &trainer.agent;
    let dim = agent.dim();
    let mut act = |state: &[f32]| -> Vec<f32> {
        if r.random {
            (0..dim).map(|_| rng.random_range(-1.0f32..=1.0)).collect()
        } else {
            agent.act(state, true, &mut rng)
        }
    };
    let task = trainer.env.task().name.clone();
    let who = if r.random { "random latents" } else { "the trained SAC high level" };
    record_episodes(r, who, &task, log, out, |e, seed, high_step, log| match &mut trainer.env {
        AnySentenceEnv::Kinematic(env) => env.record_episode(e, seed, high_step, &mut act, log),
        AnySentenceEnv::Rapier(env) => env.record_episode(e, seed, high_step, &mut act, log),
    })
}
