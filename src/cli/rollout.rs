//! `hal rollout`: run a scripted policy in the low-level environment, print
//! goals per episode, and optionally record the rollout.

use clap::{Args, ValueEnum};
use hal::env::{EnvError, ImageConfig, LowLevelConfig, LowLevelEnv};
use hal::family::{Family, InstructionSet};
use hal::rollout::{self, Policy};
use hal::scene::RelationRule;
use hal::supervisor::Supervisor;
use hal::viz::{Logger, VizError};
use hal::world::{Setting, World, WorldConfig};
use hal_kinematic::{KinematicBackend, KinematicConfig};
use hal_physics::Backend;
use hal_rapier::RapierBackend;
use miette::{IntoDiagnostic, Result};
use std::io::Write;

/// Which physics backend.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum BackendKind {
    /// rapier3d rigid-body physics (the default)
    Rapier,
    /// the analytic push model (its drive model): fast, exact
    Kinematic,
    /// the kinematic backend's first push model (see hal_kinematic::PushModel)
    #[value(name = "kinematic-transfer")]
    KinematicTransfer,
    /// the drive model without friction (see hal_kinematic::KinematicConfig::friction)
    #[value(name = "kinematic-frictionless")]
    KinematicFrictionless,
}

/// The policy of `hal rollout`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PolicyArg {
    /// the scripted oracle (low level)
    Oracle,
    /// the crafting world's scripted oracle: each task's sketch, module by module
    Sketch,
    /// uniform random actions (pushes; with --task, instructions)
    Random,
    /// the trained high level of --checkpoint (with --task)
    High,
    /// the trained flat agent of --checkpoint (with --task)
    Flat,
}

/// Arguments of `hal rollout`.
#[derive(Args, Debug)]
pub struct RolloutArgs {
    /// physics backend
    #[arg(long, value_enum, default_value = "rapier")]
    pub backend: BackendKind,
    /// objects of the world: standard (5 spheres) or diverse (5 of 15 kinds)
    #[arg(long, default_value = "standard")]
    pub setting: Setting,
    /// policy: random or the scripted oracle (low level); with --task: high (a trained
    /// `hal train high` run), flat (a `hal train flat` run) or random (random instructions)
    #[arg(long, default_value = "oracle")]
    pub policy: PolicyArg,
    /// the world: push (the CLEVR table) or crafting (the grid of policy sketches)
    #[arg(long, value_enum, default_value = "push")]
    pub world: hal::crafting::WorldKind,
    /// push world: a high-level task (`hal task list`), to record the trained agent of
    /// --checkpoint on it (feature `learn`); crafting world: one of its ten tasks (default: each in turn)
    #[arg(long)]
    pub task: Option<String>,
    /// run directory of `hal train high|flat` (with --task)
    #[cfg(feature = "learn")]
    #[arg(long)]
    pub checkpoint: Option<std::path::PathBuf>,
    /// run directory of a low level (with --task and --policy random, without --checkpoint)
    #[cfg(feature = "learn")]
    #[arg(long)]
    pub low: Option<std::path::PathBuf>,
    /// number of episodes
    #[arg(long, default_value_t = 2)]
    pub episodes: u64,
    /// steps per episode
    #[arg(long, default_value_t = 100)]
    pub steps: u32,
    /// seed of the first episode (episode e uses seed + e)
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// instruction families of the goals (default: clevr_standard or clevr_diverse, by setting)
    #[arg(long = "family")]
    pub families: Vec<String>,
    /// a fixed goal for every episode (any statement the grammar accepts)
    #[arg(long)]
    pub goal: Option<String>,
    /// also observe (and record) the 64×64 image
    #[arg(long)]
    pub image: bool,
    /// record the rollout to this rerun file (.rrd; open it with `rerun out.rrd`)
    #[cfg(feature = "rerun")]
    #[arg(long, value_name = "FILE")]
    pub rerun: Option<std::path::PathBuf>,
    /// stream the rollout to a running rerun viewer (default rerun+http://127.0.0.1:9876/proxy)
    #[cfg(feature = "rerun")]
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "")]
    pub rerun_connect: Option<String>,
    /// write steps.csv and scalars.csv into this directory
    #[arg(long, value_name = "DIR")]
    pub csv: Option<std::path::PathBuf>,
}

/// The rerun recorders the arguments ask for.
#[cfg(feature = "rerun")]
pub(crate) fn rerun_loggers(args: &RolloutArgs) -> Result<Vec<hal::viz::RerunLogger>> {
    let mut out = Vec::new();
    if let Some(path) = &args.rerun {
        out.push(hal::viz::RerunLogger::save(path).map_err(miette::Report::new)?);
    }
    if let Some(addr) = &args.rerun_connect {
        let addr = if addr.is_empty() { None } else { Some(addr.as_str()) };
        out.push(hal::viz::RerunLogger::connect(addr).map_err(miette::Report::new)?);
    }
    Ok(out)
}

/// The loggers the arguments ask for.
fn loggers(args: &RolloutArgs) -> Result<Vec<Box<dyn Logger>>> {
    let mut out: Vec<Box<dyn Logger>> = Vec::new();
    #[cfg(feature = "rerun")]
    for r in rerun_loggers(args)? {
        r.send_rollout_blueprint().map_err(miette::Report::new)?;
        out.push(Box::new(r));
    }
    if let Some(dir) = &args.csv {
        std::fs::create_dir_all(dir).into_diagnostic()?;
        out.push(Box::new(hal::viz::CsvLogger::in_dir(dir).map_err(miette::Report::new)?));
    }
    Ok(out)
}

fn instruction_set(args: &RolloutArgs) -> Result<InstructionSet> {
    let names = if args.families.is_empty() {
        vec![match args.setting {
            Setting::Standard => "clevr_standard".to_string(),
            Setting::Diverse => "clevr_diverse".to_string(),
        }]
    } else {
        args.families.clone()
    };
    let mut set = InstructionSet::default();
    for n in &names {
        let f = Family::resolve(n).map_err(miette::Report::new)?;
        set.extend(&f.instructions().map_err(miette::Report::new)?);
    }
    Ok(set)
}

/// Runs `hal rollout`, printing one line per episode and a summary to `out`.
pub fn run(args: &RolloutArgs, out: &mut impl Write) -> Result<()> {
    if args.world == hal::crafting::WorldKind::Crafting {
        return super::crafting::rollout(args, out);
    }
    if args.policy == PolicyArg::Sketch {
        return Err(miette::miette!("--policy sketch is the crafting world's oracle: add --world crafting"));
    }
    if let Some(task) = &args.task {
        #[cfg(feature = "learn")]
        return run_task(task, args, out);
        #[cfg(not(feature = "learn"))]
        return Err(miette::miette!(
            "--task {task}: a push-world task rollout runs a trained agent, which needs the `learn` feature"
        ));
    }
    if matches!(args.policy, PolicyArg::High | PolicyArg::Flat) {
        return Err(miette::miette!(
            "--policy {:?} acts on a task: give --task T and --checkpoint runs/<dir>",
            args.policy
        )
        .wrap_err("hal rollout"));
    }
    match args.backend {
        BackendKind::Rapier => run_on(RapierBackend::default(), args, out),
        BackendKind::Kinematic => run_on(KinematicBackend::new(KinematicConfig::default()), args, out),
        BackendKind::KinematicTransfer => run_on(KinematicBackend::new(KinematicConfig::transfer()), args, out),
        BackendKind::KinematicFrictionless => {
            run_on(KinematicBackend::new(KinematicConfig { friction: 0.0, ..Default::default() }), args, out)
        }
    }
}

fn run_on<B: Backend>(backend: B, args: &RolloutArgs, out: &mut impl Write) -> Result<()> {
    let world = World::new(backend, WorldConfig { setting: args.setting, ..WorldConfig::default() })
        .map_err(miette::Report::new)?;
    let sup = Supervisor::new(instruction_set(args)?, RelationRule::default());
    let image = args.image.then(ImageConfig::default);
    let config = LowLevelConfig { max_steps: args.steps, image, ..LowLevelConfig::default() };
    let mut env = LowLevelEnv::new(world, sup, config);
    let mut log = loggers(args)?;
    let mut rec = rollout::Recorder::new(&env, &mut log);
    let policy = match args.policy {
        PolicyArg::Random => Policy::Random,
        _ => Policy::Oracle,
    };
    let summaries = rollout::run(&mut env, policy, args.episodes, args.seed, args.goal.as_deref(), |e| {
        rec.observe(e)?;
        Ok::<(), CliError>(())
    })
    .map_err(|e| e.0)?;
    rec.flush().map_err(miette::Report::new)?;
    for s in &summaries {
        writeln!(
            out,
            "episode {} (seed {}): {} goals in {} steps, reward {}",
            s.episode, s.seed, s.goals, s.steps, s.reward
        )
        .into_diagnostic()?;
    }
    let (mean, std) = rollout::goals_mean_std(&summaries);
    writeln!(
        out,
        "{} policy, {} backend, {} setting: {mean:.2} ± {std:.2} goals per episode over {} episodes",
        policy,
        env.world().backend().name(),
        args.setting,
        summaries.len()
    )
    .into_diagnostic()
}

/// `hal rollout --task …`: a trained high-level or flat agent (or random
/// instructions) on a task, recorded with the high-level timeline.
#[cfg(feature = "learn")]
fn run_task(task: &str, args: &RolloutArgs, out: &mut impl Write) -> Result<()> {
    use hal::learn::cli_task::{rollout_task, TaskRollout};
    let random = match args.policy {
        PolicyArg::High | PolicyArg::Flat => false,
        PolicyArg::Random => true,
        PolicyArg::Oracle | PolicyArg::Sketch => {
            return Err(miette::miette!(
                "--task takes --policy high, flat or random (the oracle is a low-level policy)"
            ))
        }
    };
    let backend = match args.backend {
        BackendKind::Rapier => hal::learn::env::BackendKind::Rapier,
        BackendKind::Kinematic => hal::learn::env::BackendKind::Kinematic,
        BackendKind::KinematicTransfer => hal::learn::env::BackendKind::KinematicTransfer,
        BackendKind::KinematicFrictionless => hal::learn::env::BackendKind::KinematicFrictionless,
    };
    let r = TaskRollout {
        checkpoint: args.checkpoint.clone(),
        task: Some(task.to_string()),
        low: args.low.clone(),
        random,
        episodes: args.episodes,
        seed: args.seed,
        backend: Some(backend),
    };
    #[cfg(feature = "rerun")]
    {
        let mut recs = rerun_loggers(args)?;
        if recs.len() > 1 {
            return Err(miette::miette!("give one of --rerun and --rerun-connect for a task rollout"));
        }
        if let Some(mut rec) = recs.pop() {
            rec.send_task_blueprint().map_err(miette::Report::new)?;
            return rollout_task(&r, &mut rec, out);
        }
    }
    rollout_task(&r, &mut hal::viz::NullLogger, out)
}

/// An error of the rollout loop, carried as a miette report.
struct CliError(miette::Report);

impl From<EnvError> for CliError {
    fn from(e: EnvError) -> Self {
        CliError(miette::Report::new(e))
    }
}

impl From<VizError> for CliError {
    fn from(e: VizError) -> Self {
        CliError(miette::Report::new(e))
    }
}
