//! `hal task list | show T | check T --scene s.json [--json]`: the
//! high-level tasks (`grammar/tasks/*.task`, or a user's task file).

use clap::Subcommand;
use hal::scene::Scene;
use hal::task::{ConstraintKind, Task};
use miette::{IntoDiagnostic, Result};
use std::io::Write;
use std::path::PathBuf;

/// `hal task …`
#[derive(Subcommand, Debug)]
pub enum TaskCommand {
    /// The shipped tasks.
    List,
    /// A task's setting, reward, reset rule and constraints (and which are equivalent).
    Show {
        /// a shipped task's name or a task file
        task: String,
    },
    /// Which constraints of a task hold on a scene.
    Check {
        /// a shipped task's name or a task file
        task: String,
        /// the scene JSON file
        #[arg(long)]
        scene: PathBuf,
        /// print `{"task": T, "constraints": [{"text": …, "holds": bool}], "all": bool}`
        #[arg(long)]
        json: bool,
    },
}

/// Runs `hal task …`.
pub fn run(c: TaskCommand, out: &mut impl Write) -> Result<()> {
    match c {
        TaskCommand::List => {
            for n in hal::task::shipped_names() {
                let t = Task::shipped(n).expect("a shipped task");
                writeln!(out, "{n}\t{}\t{}", t.setting, t.description).into_diagnostic()?;
            }
        }
        TaskCommand::Show { task } => {
            let t = Task::resolve(&task).map_err(miette::Report::new)?;
            let classes = t.equivalence_classes(2000, 0);
            let distinct = classes.iter().max().map_or(0, |m| m + 1);
            writeln!(out, "task {} ({})\n  {}", t.name, t.file, t.description).into_diagnostic()?;
            writeln!(out, "setting {}, family {}", t.setting, t.family).into_diagnostic()?;
            writeln!(
                out,
                "reward {} when all hold, {} otherwise; {}",
                t.reward_success,
                t.reward_otherwise,
                if t.end_on_success { "the episode ends on success" } else { "episodes never end on success" }
            )
            .into_diagnostic()?;
            writeln!(out, "reset until at most {} hold (at most {} draws)", t.reset.at_most, t.reset.tries)
                .into_diagnostic()?;
            writeln!(
                out,
                "{} constraints, {} parts on 5 objects, {distinct} distinct (by agreement on 2,000 random scenes):",
                t.constraints.len(),
                t.parts(5)
            )
            .into_diagnostic()?;
            for (i, (c, g)) in t.constraints.iter().zip(&classes).enumerate() {
                let kind = match &c.kind {
                    ConstraintKind::Statement(p) => format!("statement: {p}"),
                    ConstraintKind::LeftOf { .. } => "predicate left_of".into(),
                    ConstraintKind::Sorted { .. } => "predicate sorted".into(),
                };
                let same = classes[..i].iter().position(|x| x == g);
                let note = same.map(|j| format!("  (same as ({}))", j + 1)).unwrap_or_default();
                writeln!(out, "  ({}) line {}: {}{note}\n      {kind}", i + 1, c.line, c.text).into_diagnostic()?;
            }
        }
        TaskCommand::Check { task, scene, json } => {
            let t = Task::resolve(&task).map_err(miette::Report::new)?;
            let text = hal::input::read_text(&scene).map_err(miette::Report::new)?;
            let s = Scene::from_json_named(&scene.display().to_string(), &text).map_err(miette::Report::new)?;
            if s.len() < 2 {
                return Err(miette::miette!("{}: a task needs a scene of at least 2 objects", scene.display()));
            }
            // the statements are read through the task's family: its world is the scene's
            let family = hal::family::Family::resolve(&t.family).map_err(miette::Report::new)?;
            family.check_scene(&s).map_err(|e| {
                miette::Report::new(e).wrap_err(format!(
                    "the scene {} breaks an assumption of the family `{}`",
                    scene.display(),
                    t.family
                ))
            })?;
            let check = t.check(&s);
            let holds = check.constraints();
            if json {
                #[derive(serde::Serialize)]
                struct Held<'a> {
                    text: &'a str,
                    holds: bool,
                }
                #[derive(serde::Serialize)]
                struct Report<'a> {
                    task: &'a str,
                    constraints: Vec<Held<'a>>,
                    all: bool,
                }
                let constraints =
                    t.constraints.iter().zip(&holds).map(|(c, &holds)| Held { text: &c.text, holds }).collect();
                let r = Report { task: &t.name, constraints, all: check.all() };
                writeln!(out, "{}", serde_json::to_string(&r).expect("a report serializes")).into_diagnostic()?;
            } else {
                for ((c, h), parts) in t.constraints.iter().zip(&holds).zip(&check.parts) {
                    let p = if parts.len() > 1 {
                        format!("  ({} of {} pairs)", parts.iter().filter(|&&b| b).count(), parts.len())
                    } else {
                        String::new()
                    };
                    writeln!(out, "{h}\t{}{p}", c.text).into_diagnostic()?;
                }
                writeln!(
                    out,
                    "all: {} ({} of {} parts hold; reward {})",
                    check.all(),
                    check.holding(),
                    check.total(),
                    t.reward(&check)
                )
                .into_diagnostic()?;
            }
        }
    }
    Ok(())
}
