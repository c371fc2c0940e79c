//! `hal train low|high|flat --world crafting` and `hal eval low|high|flat
//! --world crafting`: the Crafting world's learners ([`super::crafting`])
//! from the command line, with the push world's run directories:
//!
//! ```text
//! runs/<name>__<seed>__<time>/
//!   config.toml        the frozen configuration (configs/crafting_*.toml's keys)
//!   metrics.csv        one row per `log_every` episodes
//!   learning_curve.png the evaluation (and training) success against steps (also .svg)
//!   checkpoint/        weights, Adam's moments, replay, state.json
//! ```
//! A run given `--out` that already holds a checkpoint is resumed from it,
//! with its configuration (`--steps` may extend it, keeping ε's decay where
//! it was in steps, and writes the new budget into `config.toml`).

use super::crafting::{
    append_low_metrics, evaluate_task, held_line, load_modules, module_success, random_success, random_task,
    sketch_success, steps_line, task_trainer, trace_task, CraftAgent, CraftLowTrainer, CraftRunConfig, ModuleNet,
    ScriptedModules,
};
use super::device::DeviceChoice;
use super::high::run_dir;
use super::offpolicy::{append_task_metrics, truncate_task_metrics};
use super::train::{find_checkpoint, TrainError};
use crate::crafting::{Module, TASKS};
use crate::env::high::TaskEnv;
use miette::{miette, IntoDiagnostic, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// What a crafting training run is given on the command line.
#[derive(Debug, Clone, Default)]
pub struct CraftTrainOpts {
    /// `--config`
    pub config: Option<PathBuf>,
    /// `--task` (high, flat)
    pub task: Option<String>,
    /// `--low` (high): a low-level run, or `scripted`
    pub low: Option<PathBuf>,
    /// `--seed`
    pub seed: Option<u64>,
    /// `--steps`
    pub steps: Option<u64>,
    /// `--out`
    pub out: Option<PathBuf>,
    /// `--quiet`
    pub quiet: bool,
    /// `--net` (low)
    pub net: Option<ModuleNet>,
    /// `--device`: where the learner runs
    pub device: DeviceChoice,
}

fn report(e: TrainError) -> miette::Report {
    miette::Report::new(e)
}

/// Refuses the push world's flags that were given: `(flag, given)`.
pub fn refuse_push_flags(command: &str, flags: &[(&str, bool)]) -> Result<()> {
    let given: Vec<&str> = flags.iter().filter(|f| f.1).map(|f| f.0).collect();
    if given.is_empty() {
        return Ok(());
    }
    Err(miette!(
        "{} {} the push world's; `{command} --world crafting` takes --config, --seed, --steps, --out, --quiet{}",
        given.join(", "),
        if given.len() == 1 { "is" } else { "are" },
        match command {
            "hal train low" => ", --net",
            "hal train high" => ", --task, --low",
            _ => ", --task",
        }
    ))
}

fn run_config(agent: CraftAgent, o: &CraftTrainOpts, resume: Option<&Path>) -> Result<CraftRunConfig> {
    if let Some(dir) = resume {
        let mut c = CraftRunConfig::load(&dir.join("config.toml")).map_err(report)?;
        if let Some(s) = o.steps {
            extend(&mut c, s);
        }
        return Ok(c);
    }
    let mut c = match &o.config {
        Some(p) => CraftRunConfig::load(p).map_err(report)?,
        None => CraftRunConfig::defaults(agent),
    };
    if c.agent != agent {
        return Err(miette!(
            "the configuration is for agent = {}, but this is `hal train {agent} --world crafting`",
            c.agent
        ));
    }
    if let Some(t) = &o.task {
        c.task = t.clone();
    }
    if let Some(l) = &o.low {
        c.low = l.display().to_string();
    }
    if let Some(s) = o.seed {
        c.seed = s;
    }
    if let Some(s) = o.steps {
        c.schedule.total_steps = s;
    }
    if let Some(n) = o.net {
        c.net = n;
    }
    if agent != CraftAgent::Low {
        c.name = format!("{}_{}", c.name, c.task()?.name);
    }
    Ok(c)
}

/// A resumed run's new step budget `steps`. ε decays over a share of the
/// budget, so the share is rescaled to keep the decay where it was in steps:
/// a run extended after its ε reached its floor goes on at the floor, as it
/// would have had it been given the longer budget at the start (and, as
/// every step before is the same, the extended run is that longer run, up
/// to the rounding of the rescaled share).
fn extend(c: &mut CraftRunConfig, steps: u64) {
    let old = c.schedule.total_steps.max(1) as f64;
    c.dqn.eps_fraction = (c.dqn.eps_fraction * old / steps.max(1) as f64).min(1.0);
    c.schedule.total_steps = steps;
}

/// Writes `learning_curve.png|svg`: `y` columns of `metrics.csv` against `x`, in percent.
fn write_curve(dir: &Path, title: &str, x: &str, series: &[(&str, &str, bool)]) -> Result<(), TrainError> {
    use crate::viz::plot::{read_columns, Chart, Series};
    let mut names = vec![x];
    names.extend(series.iter().map(|s| s.1));
    let cols = read_columns(&dir.join("metrics.csv"), &names)?;
    let mut out = vec![];
    for (k, (label, _, dots)) in series.iter().enumerate() {
        let pts: Vec<(f64, f64)> =
            cols[0].iter().copied().zip(cols[k + 1].iter().map(|v| 100.0 * v)).filter(|p| p.1.is_finite()).collect();
        if !pts.is_empty() {
            out.push(if *dots { Series::dots(*label, pts) } else { Series::line(*label, pts) });
        }
    }
    let chart = Chart {
        title: title.into(),
        x_label: "environment steps".into(),
        y_label: "success rate (%)".into(),
        series: out,
    };
    chart.write(&dir.join("learning_curve.png"), 720, 440)?;
    chart.write(&dir.join("learning_curve.svg"), 720, 440)?;
    Ok(())
}

/// Runs `hal train <agent> --world crafting`.
pub fn train(agent: CraftAgent, o: &CraftTrainOpts, out: &mut impl Write) -> Result<()> {
    let device = super::cli::resolve(o.device)?;
    let resume = o.out.as_ref().filter(|d| find_checkpoint(d).is_some()).cloned();
    let cfg = run_config(agent, o, resume.as_deref())?;
    if resume.is_some() {
        writeln!(
            out,
            "resuming {} (its config.toml; flags other than --steps are ignored)",
            o.out.as_ref().expect("resume has --out").display()
        )
        .into_diagnostic()?;
    }
    cfg.validate().map_err(report)?;
    tch::set_num_threads(cfg.threads.max(1));
    let dir = match &o.out {
        Some(d) => d.clone(),
        None => PathBuf::from("runs").join(format!("{}__{}__{}", cfg.name, cfg.seed, super::cli::timestamp())),
    };
    // build before creating the directory: a bad task or low level leaves nothing behind
    let mut low = None;
    let mut task = None;
    match agent {
        CraftAgent::Low => {
            let mut t = CraftLowTrainer::new(cfg.clone()).map_err(report)?;
            t.learner.to_device(device);
            low = Some(t)
        }
        _ => {
            let mut t = task_trainer(&cfg).map_err(report)?;
            t.learner.to_device(device);
            if cfg.schedule.eval_every > 0 && cfg.schedule.eval_episodes > 0 {
                t.eval_env = Some(super::crafting::task_env(&cfg).map_err(report)?);
            }
            task = Some(t)
        }
    }
    std::fs::create_dir_all(&dir).into_diagnostic().map_err(|e| e.wrap_err(format!("creating {}", dir.display())))?;
    let metrics = dir.join("metrics.csv");
    // a new run's configuration, or a resumed one's new budget (so that resuming again continues it)
    if resume.is_none() || o.steps.is_some() {
        let p = dir.join("config.toml");
        std::fs::write(&p, cfg.to_toml())
            .into_diagnostic()
            .map_err(|e| e.wrap_err(format!("writing {}", p.display())))?;
    }
    let rows_per_ck = cfg.schedule.checkpoint_every.div_ceil(cfg.schedule.log_every).max(1);
    let title = format!("{}: crafting {agent}, seed {}", cfg.name, cfg.seed);
    let say = |out: &mut dyn Write, line: String| -> Result<()> {
        writeln!(out, "{line}").into_diagnostic()?;
        out.flush().into_diagnostic()
    };
    if let Some(t) = low.as_mut() {
        if resume.is_some() {
            t.load_checkpoint(&dir).map_err(report)?;
            truncate_task_metrics(&metrics, t.state.rows).map_err(report)?;
        }
        say(
            out,
            format!(
                "run {}: crafting modules ({}, {:?} hidden), {} steps, {} steps per module, relabel {:.2}",
                dir.display(),
                match cfg.net {
                    ModuleNet::Separate => "8 separate networks",
                    ModuleNet::Shared => "one shared network",
                    ModuleNet::Heads => "one network with a head per module",
                },
                cfg.dqn.hidden,
                cfg.schedule.total_steps,
                cfg.steps_per_module,
                cfg.relabel_completed
            ),
        )?;
        let trained = !t.finished();
        while !t.finished() {
            let m = t.run_row().map_err(report)?;
            append_low_metrics(&metrics, &m).map_err(report)?;
            let eval = if m.eval.is_empty() {
                String::new()
            } else {
                format!("  sketches {:>5.1} %", 100.0 * m.eval.iter().sum::<f64>() / m.eval.len() as f64)
            };
            say(
                out,
                format!(
                    "row {:>4}  episodes {:>6}  steps {:>8}  goals/ep {:>5.2}  completions/ep {:>5.2}{eval}  ε {:.3}  loss {:.4}  Q {:.3}  {:.0} steps/s",
                    m.row, m.state.episodes, m.state.steps, m.goals_per_episode, m.completions_per_episode, m.epsilon, m.loss, m.q_mean, m.steps_per_s
                ),
            )?;
            if t.state.rows.is_multiple_of(rows_per_ck) || t.finished() {
                t.save_checkpoint(&dir).map_err(report)?;
                write_curve(
                    &dir,
                    &title,
                    "charts/steps",
                    &[("sketches with the learnt modules", "charts/eval_sketch_success", true)],
                )
                .map_err(report)?;
            }
        }
        if trained {
            let (n, seed) = (20, 7_000_000 + cfg.seed);
            let learnt = t.evaluate(n, seed);
            let scripted = sketch_success(&ScriptedModules, n, seed);
            let mean = |v: &[f64]| 100.0 * v.iter().sum::<f64>() / v.len() as f64;
            say(
                out,
                format!(
                    "final: the sketches with the learnt modules succeed {:.0} % ({n} scenes a task), with the scripted ones {:.0} %; {} episodes, {} steps, {} updates, {:.0} s; run directory {}",
                    mean(&learnt), mean(&scripted), t.state.episodes, t.state.steps, t.state.updates, t.state.wall_s, dir.display()
                ),
            )?;
        } else {
            say(out, format!("nothing to do: all {} steps are done in {}", cfg.schedule.total_steps, dir.display()))?;
        }
        return Ok(());
    }
    let t = task.as_mut().expect("a task trainer");
    if resume.is_some() {
        t.load_checkpoint(&dir).map_err(report)?;
        truncate_task_metrics(&metrics, t.state.rows).map_err(report)?;
    }
    let task_name = cfg.task().map_err(report)?.name;
    say(
        out,
        format!(
            "run {}: crafting {agent} on {task_name}, {} actions{}, {} steps",
            dir.display(),
            t.env.num_actions(),
            if agent == CraftAgent::High {
                format!(" (modules of {}, T′ = {})", cfg.low, cfg.steps_per_module)
            } else {
                String::new()
            },
            cfg.schedule.total_steps
        ),
    )?;
    let trained = !t.finished();
    while !t.finished() {
        let m = t.run_row(|_| {}).map_err(report)?;
        append_task_metrics(&metrics, &m).map_err(report)?;
        say(
            out,
            format!(
                "row {:>4}  episodes {:>6}  low steps {:>8}  success {:>5.1} %  eval {:>5.1} %  ε {:.3}  loss {:.4}  Q {:.3}  {:.0} steps/s",
                m.row, m.episodes, m.low_steps, 100.0 * m.success_rate, 100.0 * m.eval_success_rate, m.epsilon, m.loss, m.q_mean, m.steps_per_s
            ),
        )?;
        if t.state.rows.is_multiple_of(rows_per_ck) || t.finished() {
            t.save_checkpoint(&dir).map_err(report)?;
            write_curve(
                &dir,
                &title,
                "charts/low_steps",
                &[
                    ("training (ε-greedy)", "charts/success_rate", false),
                    ("evaluation (greedy)", "charts/eval_success_rate", true),
                ],
            )
            .map_err(report)?;
        }
    }
    if trained {
        let ((ls, _), (rs, _)) =
            evaluate_task(t, 20, cfg.schedule.eval_epsilon, 7_000_000 + cfg.seed).map_err(report)?;
        say(
            out,
            format!(
                "final: success {:.0} % (greedy policy) vs {:.0} % (uniform random actions), 20 episodes; {} episodes, {} low-level steps, {:.0} s; run directory {}",
                100.0 * ls, 100.0 * rs, t.state.episodes, t.state.low_steps, t.state.wall_s, dir.display()
            ),
        )?;
    } else {
        say(out, format!("nothing to do: all {} steps are done in {}", cfg.schedule.total_steps, dir.display()))?;
    }
    Ok(())
}

/// What `hal eval <agent> --world crafting` is given.
#[derive(Debug, Clone)]
pub struct CraftEvalOpts {
    /// the run directory (or its checkpoint/)
    pub checkpoint: Option<PathBuf>,
    /// episodes (per task for the low level)
    pub episodes: u64,
    /// ε of the policy
    pub epsilon: f64,
    /// seed of the first episode
    pub seed: u64,
    /// uniform random actions (high, flat) instead of a trained policy
    pub random: bool,
    /// the task (with --random)
    pub task: Option<String>,
    /// with --random, high: draw among the modules Ω offers
    pub open: bool,
    /// high, flat: print up to this many failed episodes step by step
    pub failures: u64,
    /// `--device`: where the evaluated policy runs
    pub device: DeviceChoice,
}

/// Runs `hal eval <agent> --world crafting`.
pub fn eval(agent: CraftAgent, o: &CraftEvalOpts, out: &mut impl Write) -> Result<()> {
    let device = super::cli::resolve(o.device)?;
    if !(0.0..=1.0).contains(&o.epsilon) {
        return Err(miette!("--epsilon {} must be in [0, 1]", o.epsilon));
    }
    if agent == CraftAgent::Low {
        let dir = run_dir(
            o.checkpoint
                .as_deref()
                .ok_or_else(|| miette!("hal eval low --world crafting needs --checkpoint runs/<dir>"))?,
        );
        let mut learnt = load_modules(&dir, o.epsilon).map_err(report)?;
        learnt.learner.to_device(device);
        let l = sketch_success(&learnt, o.episodes, o.seed);
        let s = sketch_success(&ScriptedModules, o.episodes, o.seed);
        writeln!(out, "{:<8} {:>14} {:>16}", "task", "learnt modules", "scripted modules").into_diagnostic()?;
        for (k, t) in TASKS.iter().enumerate() {
            writeln!(out, "{:<8} {:>13.0} % {:>15.0} %", t.name, 100.0 * l[k], 100.0 * s[k]).into_diagnostic()?;
        }
        let mean = |v: &[f64]| 100.0 * v.iter().sum::<f64>() / v.len() as f64;
        writeln!(
            out,
            "mean     {:>13.0} % {:>15.0} %   ({} scenes a task from seed {}, the modules at ε {})",
            mean(&l),
            mean(&s),
            o.episodes,
            o.seed,
            o.epsilon
        )
        .into_diagnostic()?;
        let l = module_success(&learnt, o.episodes, o.seed);
        let s = module_success(&ScriptedModules, o.episodes, o.seed);
        writeln!(
            out,
            "\n{:<12} {:>14} {:>16}   (each module alone, from where its sketches need it)",
            "module", "learnt", "scripted"
        )
        .into_diagnostic()?;
        for (k, m) in Module::ALL.iter().enumerate() {
            writeln!(
                out,
                "{:<12} {:>5.0} % {:>4.1} st {:>6.0} % {:>5.1} st",
                m.name(),
                100.0 * l[k].0,
                l[k].1,
                100.0 * s[k].0,
                s[k].1
            )
            .into_diagnostic()?;
        }
        return Ok(());
    }
    if o.random {
        let name = match (&o.task, &o.checkpoint) {
            (Some(t), _) => t.clone(),
            (None, Some(c)) => CraftRunConfig::load(&run_dir(c).join("config.toml")).map_err(report)?.task,
            (None, None) => return Err(miette!("--random needs --task T (or a run's --checkpoint)")),
        };
        let task = crate::crafting::CraftTask::named(&name).ok_or_else(|| {
            miette!("--task {name} is not a crafting task; the tasks are {}", crate::crafting::CraftTask::names())
        })?;
        let r = random_success(task, agent == CraftAgent::High, o.open, o.episodes, o.seed);
        let what = match (agent, o.open) {
            (CraftAgent::High, false) => "random modules (scripted, T′ = 5)",
            (CraftAgent::High, true) => "random open modules (scripted, T′ = 5, among those Ω offers)",
            _ => "random actions",
        };
        return writeln!(out, "{what} on {name}: success {:.1} % over {} episodes", 100.0 * r, o.episodes)
            .into_diagnostic();
    }
    let dir =
        run_dir(o.checkpoint.as_deref().ok_or_else(|| miette!("give --checkpoint runs/<dir>, or --random --task T"))?);
    let cfg = CraftRunConfig::load(&dir.join("config.toml")).map_err(report)?;
    if cfg.agent != agent {
        return Err(miette!("{} is a crafting {} run, not a {agent} one", dir.display(), cfg.agent));
    }
    let mut t = task_trainer(&cfg).map_err(report)?;
    t.learner.to_device(device);
    t.load_policy(&dir).map_err(report)?;
    // with --failures, the traced evaluation gives the figures too: its episodes are evaluated once
    let (traces, (ls, lr), (rs, rr)) = if o.failures > 0 {
        let (traces, figures) = trace_task(&mut t, o.episodes, o.epsilon, o.seed).map_err(report)?;
        (traces, figures, random_task(&mut t, o.episodes, o.seed).map_err(report)?)
    } else {
        let (figures, random) = evaluate_task(&mut t, o.episodes, o.epsilon, o.seed).map_err(report)?;
        (Vec::new(), figures, random)
    };
    writeln!(
        out,
        "crafting {agent} on {}: success {:.1} %, return {lr:.2} (ε {}) vs {:.1} %, {rr:.2} (uniform random actions), {} episodes",
        cfg.task,
        100.0 * ls,
        o.epsilon,
        100.0 * rs,
        o.episodes
    )
    .into_diagnostic()?;
    if o.failures > 0 {
        let failed: Vec<_> = traces.iter().filter(|e| !e.success).collect();
        writeln!(
            out,
            "\n{} of {} episodes failed; the first {}:",
            failed.len(),
            traces.len(),
            failed.len().min(o.failures as usize)
        )
        .into_diagnostic()?;
        for e in failed.iter().take(o.failures as usize) {
            writeln!(
                out,
                "seed {} ({} steps): {}\n    held at the end: {}",
                e.seed,
                e.low_steps(),
                steps_line(e, agent == CraftAgent::High),
                held_line(e)
            )
            .into_diagnostic()?;
        }
    }
    Ok(())
}
