//! `hal rollout --world crafting`: the sketch oracle or random actions on
//! the Crafting world's tasks, printed per episode and optionally recorded.

use super::rollout::{PolicyArg, RolloutArgs};
use hal::crafting::env::CraftEnv;
#[cfg(feature = "rerun")]
use hal::crafting::family::{CraftFamily, Statement};
use hal::crafting::sketch::SketchPolicy;
use hal::crafting::{Action, CraftTask, TASKS};
use miette::{miette, IntoDiagnostic, Result};
use rand::{Rng, SeedableRng};
use std::io::Write;

/// The text the shipped family gives a module (its canonical reading).
#[cfg(feature = "rerun")]
pub fn module_text(m: hal::crafting::Module) -> String {
    let f = CraftFamily::shipped();
    let s = match m {
        hal::crafting::Module::Get(k) => Statement::Got(k),
        hal::crafting::Module::Make(n) => Statement::Made(n),
    };
    f.statement_index(s).map_or_else(|| m.name(), |i| f.text_of(i).to_string())
}

/// Runs `hal rollout --world crafting`.
pub fn rollout(args: &RolloutArgs, out: &mut impl Write) -> Result<()> {
    let sketch = match args.policy {
        PolicyArg::Sketch | PolicyArg::Oracle => true,
        PolicyArg::Random => false,
        p => {
            return Err(miette!(
                "--policy {p:?} is not a crafting policy: the crafting world takes --policy sketch (its oracle, also `oracle`) or random"
            ))
        }
    };
    let tasks: Vec<&'static CraftTask> = match &args.task {
        Some(t) => vec![CraftTask::named(t)
            .ok_or_else(|| miette!("--task {t} is not a crafting task; the tasks are {}", CraftTask::names()))?],
        None => TASKS.iter().collect(),
    };
    #[cfg(feature = "rerun")]
    let mut rec = {
        if args.rerun_connect.is_some() {
            return Err(miette!("--rerun-connect: the crafting world records to a file (--rerun out.rrd)"));
        }
        args.rerun.as_ref().map(hal::viz::crafting::CraftRecorder::save).transpose().map_err(miette::Report::new)?
    };
    let mut wins = 0u64;
    #[cfg(feature = "rerun")]
    let mut global = 0u64;
    for e in 0..args.episodes {
        let task = tasks[e as usize % tasks.len()];
        let seed = args.seed + e;
        let mut env = CraftEnv::new(Some(task), args.steps);
        env.reset(seed);
        let mut policy = SketchPolicy::new(task);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0xC2AF);
        let mut done = None;
        #[cfg(feature = "rerun")]
        let mut frame = |env: &CraftEnv, step: Option<&hal::crafting::env::CraftStep>, p: &SketchPolicy, t: u32| {
            let Some(r) = rec.as_mut() else { return Ok(()) };
            let text = match p.module() {
                _ if !sketch => None,
                Some(m) => Some((m.name(), module_text(m))),
                None => Some(("sketch done".to_string(), "every module of the sketch is completed".to_string())),
            };
            let frame = hal::viz::crafting::CraftFrame {
                episode: e,
                step: global,
                t,
                state: env.state(),
                outcome: step,
                module: text.as_ref().map(|(n, t)| (n.as_str(), t.as_str())),
                task: Some((task.name, task.sketch, task.sketch.len() - p.remaining())),
            };
            global += 1;
            r.log_frame(&frame).map_err(miette::Report::new)
        };
        #[cfg(feature = "rerun")]
        frame(&env, None, &policy, 0)?;
        for t in 1..=args.steps {
            let a = if sketch { policy.act(env.state()) } else { Action::ALL[rng.random_range(0..Action::ALL.len())] };
            let step = env.step(a);
            policy.observe(&step.outcome);
            #[cfg(feature = "rerun")]
            frame(&env, Some(&step), &policy, t)?;
            if step.terminated {
                done = Some(t);
                break;
            }
            if step.truncated {
                break;
            }
        }
        wins += u64::from(done.is_some());
        match done {
            Some(t) => writeln!(out, "episode {e} (seed {seed}), task {}: done in {t} steps", task.name),
            None => writeln!(out, "episode {e} (seed {seed}), task {}: not done in {} steps", task.name, args.steps),
        }
        .into_diagnostic()?;
    }
    #[cfg(feature = "rerun")]
    if let Some(r) = rec.as_mut() {
        r.flush().map_err(miette::Report::new)?;
    }
    writeln!(
        out,
        "{} policy, crafting world: {wins} of {} episodes done ({:.0} %)",
        if sketch { "sketch" } else { "random" },
        args.episodes,
        100.0 * wins as f64 / args.episodes.max(1) as f64
    )
    .into_diagnostic()
}
