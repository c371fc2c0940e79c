//! `hal rollout`: run a scripted policy in the low-level environment, print
//! goals per episode, and optionally record the rollout.

use clap::{Args, ValueEnum};
use hal::env::{EnvError, LowLevelConfig, LowLevelEnv};
use hal::family::{Family, InstructionSet};
use hal::rollout::{self, Event, Policy};
use hal::scene::RelationRule;
use hal::supervisor::Supervisor;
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
    /// the analytic push model: fast, exact
    Kinematic,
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
    /// policy: random, or the scripted oracle
    #[arg(long, default_value = "oracle")]
    pub policy: Policy,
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
    match args.backend {
        BackendKind::Rapier => run_on(RapierBackend::default(), args, out),
        BackendKind::Kinematic => run_on(KinematicBackend::new(KinematicConfig::default()), args, out),
    }
}

fn run_on<B: Backend>(backend: B, args: &RolloutArgs, out: &mut impl Write) -> Result<()> {
    let world = World::new(backend, WorldConfig { setting: args.setting, ..WorldConfig::default() })
        .map_err(miette::Report::new)?;
    let sup = Supervisor::new(instruction_set(args)?, RelationRule::default());
    let config = LowLevelConfig { max_steps: args.steps, ..LowLevelConfig::default() };
    let mut env = LowLevelEnv::new(world, sup, config);
    let summaries =
        rollout::run(&mut env, args.policy, args.episodes, args.seed, args.goal.as_deref(), |_e: &Event<'_>| {
            Ok::<(), CliError>(())
        })
        .map_err(|e| e.0)?;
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
        args.policy,
        env.world().backend().name(),
        args.setting,
        summaries.len()
    )
    .into_diagnostic()
}

/// An error of the rollout loop, carried as a miette report.
struct CliError(miette::Report);

impl From<EnvError> for CliError {
    fn from(e: EnvError) -> Self {
        CliError(miette::Report::new(e))
    }
}
