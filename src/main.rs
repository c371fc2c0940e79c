//! The `hal` command line: parse, check, describe, answer, families, benchmarks, CLEVR data.

#![allow(clippy::result_large_err)]

mod cli;

use clap::{Parser, Subcommand, ValueEnum};
use hal::family::{Family, InstructionSet, Split, SplitKind};
use hal::lang::{self, Lexicon};
use hal::program::Program;
use hal::scene::{RelationGraph, RelationRule, Scene};
use hal::supervisor::Supervisor;
use miette::{miette, IntoDiagnostic, Result, WrapErr};
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(
    name = "hal",
    version,
    about = "Language as an abstraction for hierarchical RL: instructions, programs, Ψ and Ω"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Rule {
    /// CLEVR-Robot: cosine > 0.6 and distance < 0.7
    Cone,
    /// CLEVR v1.0: dot with the camera direction > 0.2
    Clevr,
}

impl Rule {
    fn relation_rule(self) -> RelationRule {
        match self {
            Rule::Cone => RelationRule::default(),
            Rule::Clevr => RelationRule::clevr(),
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum Format {
    /// the pipeline text form
    Text,
    /// CLEVR's JSON node list
    Clevr,
}

#[derive(Subcommand)]
enum Command {
    /// Train a low-level policy, or measure the learner (feature `learn`).
    #[cfg(feature = "learn")]
    Train {
        #[command(subcommand)]
        command: hal::learn::cli::TrainCommand,
    },
    /// Evaluate a trained policy (feature `learn`).
    #[cfg(feature = "learn")]
    Eval {
        #[command(subcommand)]
        command: hal::learn::cli::EvalCommand,
    },
    /// Decode sentences with a trained sentence generator (feature `learn`).
    #[cfg(feature = "learn")]
    Generate(hal::learn::generator::GenerateArgs),
    /// Parse an instruction: print its program, or a located diagnostic.
    Parse {
        /// the instruction
        text: String,
        /// output form
        #[arg(long, value_enum, default_value = "text")]
        format: Format,
        /// families whose lexicons to use (names or paths; default: clevr)
        #[arg(long = "family")]
        families: Vec<String>,
    },
    /// Ψ: is an instruction satisfied by a scene? Batch: --scenes + --instructions.
    Check {
        /// the instruction (single mode)
        text: Option<String>,
        /// a scene JSON file (single mode)
        #[arg(long, conflicts_with = "scenes")]
        scene: Option<PathBuf>,
        /// the scene before a step (single mode): the instruction is checked
        /// over the transition from it to --scene, as a motion goal ("Push the
        /// red ball left of where it was") must be
        #[arg(long, requires = "scene")]
        before: Option<PathBuf>,
        /// with --before: the distance (m) an object's centre must travel to
        /// have moved (the environments' movement threshold)
        #[arg(long, default_value_t = 0.05, requires = "before")]
        threshold: f64,
        /// a JSON-lines file of scenes (batch mode)
        #[arg(long, requires = "instructions")]
        scenes: Option<PathBuf>,
        /// a file with one instruction per line (batch mode)
        #[arg(long)]
        instructions: Option<PathBuf>,
        /// relation rule
        #[arg(long, value_enum, default_value = "cone")]
        rule: Rule,
        /// families whose lexicons to use
        #[arg(long = "family")]
        families: Vec<String>,
    },
    /// Answer a question about a scene, as CLEVR writes answers. Batch: --scenes + --questions.
    Answer {
        /// the question (single mode)
        text: Option<String>,
        /// a scene JSON file
        #[arg(long, conflicts_with = "scenes")]
        scene: Option<PathBuf>,
        /// a JSON-lines file of scenes (batch mode)
        #[arg(long, requires = "questions")]
        scenes: Option<PathBuf>,
        /// JSON lines `{"scene_index": N, "question": "…"}` (batch mode)
        #[arg(long)]
        questions: Option<PathBuf>,
        /// relation rule
        #[arg(long, value_enum, default_value = "clevr")]
        rule: Rule,
    },
    /// Run a CLEVR JSON program on a scene.
    RunProgram {
        /// the scene JSON file
        #[arg(long)]
        scene: PathBuf,
        /// the program JSON file
        program: PathBuf,
        /// relation rule
        #[arg(long, value_enum, default_value = "clevr")]
        rule: Rule,
    },
    /// Ω: every instruction of the families that applies to a scene, with its truth value.
    Describe {
        /// the scene JSON file
        #[arg(long)]
        scene: PathBuf,
        /// families (names or paths; default: clevr_standard)
        #[arg(long = "family")]
        families: Vec<String>,
        /// print only the true ones
        #[arg(long)]
        true_only: bool,
        /// print every surface form, not one text per meaning
        #[arg(long)]
        all_forms: bool,
        /// relation rule
        #[arg(long, value_enum, default_value = "cone")]
        rule: Rule,
    },
    /// High-level tasks: list, show, check a scene.
    Task {
        #[command(subcommand)]
        command: cli::task::TaskCommand,
    },
    /// Instruction families: list, show, expand, verify, split.
    Family {
        #[command(subcommand)]
        command: FamilyCommand,
    },
    /// Render a scene to a PNG (the image observation's renderer).
    Render {
        /// seed of the generated scene (ChaCha8Rng)
        #[arg(long, default_value_t = 0, conflicts_with = "scene")]
        seed: u64,
        /// which reset rule generates the scene
        #[arg(long, value_enum, default_value = "standard", conflicts_with = "scene")]
        setting: RenderSetting,
        /// render this scene JSON file instead of a generated one
        #[arg(long)]
        scene: Option<PathBuf>,
        /// the reference perspective view or the top-down view
        #[arg(long, value_enum, default_value = "perspective")]
        camera: RenderCamera,
        /// width and height in pixels
        #[arg(long, default_value_t = 64)]
        size: usize,
        /// rays per pixel along each axis (antialiasing)
        #[arg(long, default_value_t = 2)]
        supersample: usize,
        /// draw the pusher at X,Y (resting on the table)
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, value_name = "X,Y")]
        pusher: Option<Vec<f64>>,
        /// the PNG to write
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Run a scripted policy (random or the oracle) in the low-level
    /// environment and print goals per episode.
    Rollout(cli::rollout::RolloutArgs),
    /// Plot goals per episode of one or more training runs (their metrics.csv) to a PNG or SVG.
    Plot(cli::plot::PlotArgs),
    /// Measure the speed figures (language, renderer, world) and print them beside the reference's.
    Bench {
        /// measuring time per figure, in seconds
        #[arg(long, default_value_t = 1.0)]
        seconds: f64,
        /// which figures
        #[arg(long, value_enum, default_value = "all")]
        suite: BenchSuite,
    },
    /// Compare the kinematic push models with rapier on random pushes: displacements, end
    /// positions, and which of the standard family's statements become true.
    Physics {
        /// number of random pushes
        #[arg(long, default_value_t = 2000)]
        pushes: usize,
        /// every scene first walks up to this many random pushes (so mid-episode scenes appear)
        #[arg(long, default_value_t = 20)]
        walk: usize,
        /// seed of the scenes and pushes
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// CLEVR v1.0 data generated by CLEVR's rules (scenes and all 90 question families).
    Clevr {
        #[command(subcommand)]
        command: ClevrCommand,
    },
}

#[derive(Subcommand)]
enum ClevrCommand {
    /// Write scenes.jsonl and questions.jsonl (the batch formats of `hal answer`).
    Generate {
        /// number of scenes
        #[arg(long, default_value_t = 10)]
        scenes: usize,
        /// seed of scenes and questions
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// questions per scene (one per family tried; CLEVR uses 10)
        #[arg(long, default_value_t = 10)]
        questions_per_scene: usize,
        /// output directory
        #[arg(long, default_value = ".")]
        out: PathBuf,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum RenderSetting {
    /// five rubber spheres in the five colours
    Standard,
    /// five distinct (colour, shape) pairs
    Diverse,
}

#[derive(Clone, Copy, ValueEnum)]
enum RenderCamera {
    /// the reference MuJoCo camera (azimuth 90°, elevation −45°)
    Perspective,
    /// orthographic, straight down at the area inside the walls
    Top,
}

#[derive(Subcommand)]
enum FamilyCommand {
    /// The shipped families.
    List,
    /// A family's slots, templates and sizes.
    Show {
        /// name or path
        family: String,
    },
    /// Every surface form with its program (tab-separated).
    Expand {
        /// name or path
        family: String,
        /// print at most this many
        #[arg(long)]
        limit: Option<usize>,
    },
    /// Check that every surface form parses to its template's program.
    Verify {
        /// name or path
        family: String,
    },
    /// The train/test split of a family's instructions.
    Split {
        /// name or path
        family: String,
        /// standard (random 70/30), systematic (the meanings anchored on the held-out word)
        /// or systematic_any_form (every text with the held-out word in its first half)
        #[arg(long, default_value = "standard")]
        kind: SplitKind,
        /// seed of the standard split
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// print the test set instead of the training set
        #[arg(long)]
        test: bool,
    },
}

fn main() -> Result<()> {
    // Errors read by a script or written to a log (stderr not a terminal) keep
    // each message on one line, so that a grep for a phrase does not depend on
    // where a path's length happened to wrap it.
    if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        miette::set_hook(Box::new(|_| Box::new(miette::MietteHandlerOpts::new().wrap_lines(false).build())))?;
    }
    let cli = Cli::parse();
    let out = std::io::stdout();
    let mut out = std::io::BufWriter::new(out.lock());
    match cli.command {
        Command::Parse { text, format, families } => {
            let lex = lexicon(&resolve_families(&families)?);
            let p = lang::parse_with(&text, &lex).map_err(miette::Report::new)?;
            match format {
                Format::Text => writeln!(out, "{p}").into_diagnostic()?,
                Format::Clevr => writeln!(out, "{}", p.to_clevr_json()).into_diagnostic()?,
            }
        }
        Command::Check { text, scene, before, threshold, scenes, instructions, rule, families } => {
            let families = resolve_families(&families)?;
            let lex = lexicon(&families);
            let rule = rule.relation_rule();
            match (scenes, instructions) {
                (Some(scenes), Some(instructions)) => {
                    let texts = read_lines(&instructions)?;
                    let mut programs = Vec::with_capacity(texts.len());
                    for (line, t) in &texts {
                        let p = lang::parse_with(t, &lex).map_err(|e| {
                            miette::Report::new(e).wrap_err(format!("{}:{line}", instructions.display()))
                        })?;
                        programs.push(p);
                    }
                    let mut set = hal::program::CompiledSet::new();
                    let ids: Vec<usize> = programs.iter().map(|p| set.add(p)).collect();
                    let mut ev = set.evaluation();
                    for_each_scene(&scenes, |at, s| {
                        check_assumptions(&families, &s, at)?;
                        let g = RelationGraph::new(&s, &rule);
                        set.run(&g, &mut ev);
                        let vals: Vec<bool> = ids.iter().map(|&i| ev.holds(i)).collect();
                        writeln!(out, "{}", serde_json::to_string(&vals).expect("json")).into_diagnostic()
                    })?;
                }
                _ => {
                    let text = text.ok_or_else(|| miette!("give an instruction, or --scenes with --instructions"))?;
                    let scene = scene.ok_or_else(|| miette!("give --scene <file>"))?;
                    let s = read_scene(&scene)?;
                    let p = lang::parse_with(&text, &lex).map_err(miette::Report::new)?;
                    check_assumptions(&families, &s, &scene.display().to_string())?;
                    let g = match &before {
                        Some(b) => {
                            let s0 = read_scene(b)?;
                            check_assumptions(&families, &s0, &b.display().to_string())?;
                            RelationGraph::try_transition(&s0, &s, &rule, threshold)
                                .map_err(|e| miette!("{e} (--before {}, --scene {})", b.display(), scene.display()))?
                        }
                        None => RelationGraph::new(&s, &rule),
                    };
                    // a motion goal over one scene has no answer: say so, rather than "false"
                    let holds = p.try_holds(&g).map_err(|e| {
                        miette::Report::new(e.located("instruction", &text))
                            .wrap_err("give the scene before the step with --before")
                    })?;
                    writeln!(out, "{holds}").into_diagnostic()?;
                }
            }
        }
        Command::Answer { text, scene, scenes, questions, rule } => {
            let rule = rule.relation_rule();
            match (scenes, questions) {
                (Some(scenes), Some(questions)) => {
                    let mut all = vec![];
                    for_each_scene(&scenes, |_, s| {
                        all.push(s);
                        Ok(())
                    })?;
                    let graphs: Vec<RelationGraph> = all.iter().map(|s| RelationGraph::new(s, &rule)).collect();
                    #[derive(serde::Deserialize)]
                    struct Q {
                        scene_index: usize,
                        question: String,
                    }
                    for (ln, line) in read_lines(&questions)? {
                        let q: Q = match serde_json::from_str(&line) {
                            Ok(q) => q,
                            Err(e) => {
                                writeln!(out, "error: {}:{ln}: {e}", questions.display()).into_diagnostic()?;
                                continue;
                            }
                        };
                        let answer = match graphs.get(q.scene_index) {
                            None => format!("error: {}:{ln}: no scene {}", questions.display(), q.scene_index),
                            Some(g) => match answer(&q.question, g) {
                                Ok(a) => a,
                                Err(e) => format!("error: {}:{ln}: {e}", questions.display()),
                            },
                        };
                        writeln!(out, "{answer}").into_diagnostic()?;
                    }
                }
                _ => {
                    let text = text.ok_or_else(|| miette!("give a question, or --scenes with --questions"))?;
                    let scene = scene.ok_or_else(|| miette!("give --scene <file>"))?;
                    let g = RelationGraph::new(&read_scene(&scene)?, &rule);
                    let p = lang::parse(&text).map_err(miette::Report::new)?;
                    // a `unique` that fails underlines the words that had to name one object
                    let v = p.eval(&g).map_err(|e| {
                        miette::Report::new(e.located("question", &text))
                            .wrap_err("the question has no answer on this scene")
                    })?;
                    writeln!(out, "{v}").into_diagnostic()?;
                }
            }
        }
        Command::RunProgram { scene, program, rule } => {
            let g = RelationGraph::new(&read_scene(&scene)?, &rule.relation_rule());
            let text = hal::input::read_text(&program).map_err(miette::Report::new)?;
            let p = Program::from_clevr_json(&text).map_err(|e| miette!("{}: {e}", program.display()))?;
            let v = p.eval(&g).map_err(|e| miette!("the program has no answer on this scene: {e}"))?;
            writeln!(out, "{v}").into_diagnostic()?;
        }
        Command::Describe { scene, families, true_only, all_forms, rule } => {
            let families = if families.is_empty() { vec!["clevr_standard".to_string()] } else { families };
            let set = instruction_set(&families)?;
            let s = read_scene(&scene)?;
            let mut sup = Supervisor::new(set, rule.relation_rule());
            let misfit = |e| scene_misfit(e, &scene.display().to_string());
            if all_forms {
                for (i, truth) in sup.describe_texts(&s).map_err(misfit)? {
                    if truth || !true_only {
                        writeln!(out, "{truth}\t{}", sup.instructions().instructions()[i].text).into_diagnostic()?;
                    }
                }
            } else {
                for (m, truth) in sup.describe(&s).map_err(misfit)? {
                    if truth || !true_only {
                        writeln!(out, "{truth}\t{}", sup.instructions().text_of(m)).into_diagnostic()?;
                    }
                }
            }
        }
        Command::Family { command } => family_command(command, &mut out)?,
        Command::Render { seed, setting, scene, camera, size, supersample, pusher, output } => {
            render_command(seed, setting, scene, camera, size, supersample, pusher, &output)?;
            writeln!(out, "wrote {}", output.display()).into_diagnostic()?;
        }
        Command::Rollout(args) => cli::rollout::run(&args, &mut out)?,
        Command::Plot(args) => cli::plot::run(&args, &mut out)?,
        Command::Bench { seconds, suite } => bench(seconds, suite, &mut out)?,
        Command::Physics { pushes, walk, seed } => physics_command(pushes, walk, seed, &mut out)?,
        Command::Clevr { command: ClevrCommand::Generate { scenes, seed, questions_per_scene, out: dir } } => {
            let cfg = hal::clevr::DatasetConfig { scenes, seed, questions_per_scene, ..Default::default() };
            let data = cfg.generate().map_err(miette::Report::new)?;
            data.write(&dir).into_diagnostic().wrap_err_with(|| format!("writing into {}", dir.display()))?;
            writeln!(
                out,
                "{} scenes, {} questions -> {}, {}",
                data.scenes.len(),
                data.questions.len(),
                dir.join("scenes.jsonl").display(),
                dir.join("questions.jsonl").display()
            )
            .into_diagnostic()?;
        }
        Command::Task { command } => cli::task::run(command, &mut out)?,
        #[cfg(feature = "learn")]
        Command::Train { command } => hal::learn::cli::train(command, &mut out)?,
        #[cfg(feature = "learn")]
        Command::Eval { command } => hal::learn::cli::eval(command, &mut out)?,
        #[cfg(feature = "learn")]
        Command::Generate(args) => hal::learn::generator::generate_cli(&args, &mut out)?,
    }
    out.flush().into_diagnostic()
}

fn answer(q: &str, g: &RelationGraph) -> std::result::Result<String, String> {
    let p = lang::parse(q).map_err(|e| e.to_string())?;
    p.eval(g).map(|v| v.to_string()).map_err(|e| format!("no answer: {}", e.located("question", q)))
}

fn resolve_families(names: &[String]) -> Result<Vec<Family>> {
    names.iter().map(|f| Family::resolve(f).map_err(miette::Report::new)).collect()
}

/// The CLEVR lexicon and the families' words.
fn lexicon(families: &[Family]) -> Lexicon {
    let mut lex = Family::clevr().lexicon.clone();
    for f in families {
        lex.extend(&f.lexicon);
    }
    lex
}

/// The scene (`at` names it) must satisfy what every family assumes of its objects.
fn check_assumptions(families: &[Family], scene: &Scene, at: &str) -> Result<()> {
    for f in families {
        f.check_scene(scene).map_err(|e| scene_misfit(e, at))?;
    }
    Ok(())
}

fn scene_misfit(e: hal::family::AssumptionError, at: &str) -> miette::Report {
    miette::Report::new(e).wrap_err(format!("the scene {at} breaks an assumption of the family"))
}

fn instruction_set(families: &[String]) -> Result<InstructionSet> {
    let mut set = InstructionSet::default();
    for f in families {
        let fam = Family::resolve(f).map_err(miette::Report::new)?;
        set.extend(&fam.instructions().map_err(miette::Report::new)?);
    }
    Ok(set)
}

fn read_scene(path: &Path) -> Result<Scene> {
    let text = hal::input::read_text(path).map_err(miette::Report::new)?;
    Scene::from_json_named(&path.display().to_string(), &text).map_err(miette::Report::new)
}

/// The non-blank lines of a file, with their line numbers.
fn read_lines(path: &Path) -> Result<Vec<(usize, String)>> {
    hal::input::read_lines(path).map_err(miette::Report::new)
}

/// Every scene of a JSON-lines file, with its name (`file:line`).
fn for_each_scene(path: &Path, mut f: impl FnMut(&str, Scene) -> Result<()>) -> Result<()> {
    for (line, text) in read_lines(path)? {
        let at = format!("{}:{line}", path.display());
        let s = Scene::from_json_named(&at, &text).map_err(miette::Report::new)?;
        f(&at, s)?;
    }
    Ok(())
}

fn family_command(c: FamilyCommand, out: &mut impl Write) -> Result<()> {
    match c {
        FamilyCommand::List => {
            for (name, _) in hal::family::SHIPPED {
                let f = Family::shipped(name).expect("ships");
                let set = f.instructions().map_err(miette::Report::new)?;
                writeln!(out, "{name}\t{} texts\t{} meanings\t{}", set.len(), set.meanings().len(), f.description)
                    .into_diagnostic()?;
            }
        }
        FamilyCommand::Show { family } => {
            let f = Family::resolve(&family).map_err(miette::Report::new)?;
            let set = f.instructions().map_err(miette::Report::new)?;
            writeln!(out, "family {}: {}", f.name, f.description).into_diagnostic()?;
            writeln!(out, "{} texts, {} meanings, {} words", set.len(), set.meanings().len(), f.lexicon.len())
                .into_diagnostic()?;
            if !f.domain.fixed.is_empty() {
                let v: Vec<String> = f.domain.fixed.iter().map(|v| format!("{} {v}", v.attribute())).collect();
                writeln!(out, "assume {}", v.join(", ")).into_diagnostic()?;
            }
            for s in &f.slots {
                let v: Vec<&str> = s.values.iter().map(|v| v.name()).collect();
                writeln!(out, "slot {}: {}", s.name, v.join(" | ")).into_diagnostic()?;
            }
            for t in &f.templates {
                writeln!(out, "template {} ({} bindings)\n  program {}", t.name, f.bindings(t).len(), t.program_text)
                    .into_diagnostic()?;
            }
        }
        FamilyCommand::Expand { family, limit } => {
            let f = Family::resolve(&family).map_err(miette::Report::new)?;
            let set = f.instructions().map_err(miette::Report::new)?;
            for ins in set.instructions().iter().take(limit.unwrap_or(usize::MAX)) {
                writeln!(out, "{}\t{}", ins.text, set.meanings()[ins.meaning].program).into_diagnostic()?;
            }
        }
        FamilyCommand::Verify { family } => {
            let f = Family::resolve(&family).map_err(miette::Report::new)?;
            let n = f.verify().map_err(|e| miette!("{e}"))?;
            writeln!(out, "ok: all {n} surface forms of {} parse to their programs", f.name).into_diagnostic()?;
        }
        FamilyCommand::Split { family, kind, seed, test } => {
            let f = Family::resolve(&family).map_err(miette::Report::new)?;
            let set = f.instructions().map_err(miette::Report::new)?;
            let split = Split::of_family(&f, &set, kind, seed);
            for &i in if test { &split.test } else { &split.train } {
                writeln!(out, "{}", set.instructions()[i].text).into_diagnostic()?;
            }
        }
    }
    Ok(())
}

fn bench(seconds: f64, suite: BenchSuite, out: &mut impl Write) -> Result<()> {
    let mut figures = Vec::new();
    if matches!(suite, BenchSuite::All | BenchSuite::Language) {
        figures.extend(hal::bench::language(seconds).figures);
    }
    if matches!(suite, BenchSuite::All | BenchSuite::Render) {
        figures.extend(hal::bench::render(seconds).figures);
    }
    if matches!(suite, BenchSuite::All | BenchSuite::World) {
        figures.extend(hal::bench::world(seconds).figures);
    }
    #[cfg(feature = "learn")]
    if matches!(suite, BenchSuite::All | BenchSuite::High) {
        figures.extend(hal::learn::high::bench(seconds).map_err(miette::Report::new)?.figures);
    }
    write!(out, "{}", hal::bench::Report { figures }.table()).into_diagnostic()
}

/// `hal physics`: the kinematic models against rapier on the same scenes and pushes.
fn physics_command(pushes: usize, walk: usize, seed: u64, out: &mut impl Write) -> Result<()> {
    use hal::world::compare::{compare, Agreement, Quantiles};
    use hal::world::WorldConfig;
    use hal_kinematic::{KinematicBackend, KinematicConfig};
    use hal_rapier::RapierBackend;
    if pushes == 0 {
        return Err(miette!("--pushes must be at least 1"));
    }
    let set = Family::shipped("clevr_standard")
        .expect("the standard family ships")
        .instructions()
        .map_err(miette::Report::new)?;
    let mut sup = Supervisor::new(set, RelationRule::default());
    let config = WorldConfig::default();
    let run = |sup: &mut Supervisor, k: KinematicConfig| {
        compare(RapierBackend::default(), KinematicBackend::new(k), &config, sup, pushes, walk, seed)
            .map_err(miette::Report::new)
    };
    let drive = run(&mut sup, KinematicConfig::default())?;
    let frictionless = run(&mut sup, KinematicConfig { friction: 0.0, ..Default::default() })?;
    let transfer = run(&mut sup, KinematicConfig::transfer())?;
    let q = |q: Quantiles| format!("{:.3} ({:.3}–{:.3})", q.median, q.p10, q.p90);
    let pct = |x: f64| format!("{:.1} %", 100.0 * x);
    let us = |s: f64| format!("{:.2} µs", s * 1e6);
    let row = |out: &mut dyn Write, name: &str, f: &dyn Fn(&Agreement) -> String, rapier: String| {
        writeln!(out, "| {name} | {rapier} | {} | {} | {} |", f(&drive), f(&frictionless), f(&transfer))
            .into_diagnostic()
    };
    writeln!(out, "{pushes} random standard pushes (scenes walk up to {walk} pushes first, seed {seed}); reference figures: median displacement 0.217 m\n").into_diagnostic()?;
    writeln!(out, "| figure | rapier | kinematic (drive) | kinematic (frictionless drive) | kinematic (transfer) |\n|---|---|---|---|---|")
        .into_diagnostic()?;
    row(out, "pushed object's displacement, m: median (p10–p90)", &|a| q(a.b.displacement), q(drive.a.displacement))?;
    row(
        out,
        "lone sphere pushed E / NE, m",
        &|a| format!("{:.3} / {:.3}", a.b.free_cardinal, a.b.free_diagonal),
        format!("{:.3} / {:.3}", drive.a.free_cardinal, drive.a.free_diagonal),
    )?;
    row(
        out,
        "statements made true per push",
        &|a| format!("{:.2}", a.b.became_true),
        format!("{:.2}", drive.a.became_true),
    )?;
    row(out, "time per push", &|a| us(a.b.seconds_per_push), us(drive.a.seconds_per_push))?;
    row(out, "end position against rapier's, m: median (p10–p90)", &|a| q(a.position_error), "—".into())?;
    row(out, "statements with rapier's truth value after the push", &|a| pct(a.truth), "—".into())?;
    row(out, "pushes leaving exactly rapier's true statements", &|a| pct(a.same_truth_set), "—".into())?;
    row(out, "pushes making exactly rapier's statements true", &|a| pct(a.same_became_true), "—".into())?;
    row(
        out,
        "… of the pushes in which rapier moves only the pushed object",
        &|a| pct(a.same_became_true_solo),
        pct(1.0 - drive.contact_pushes),
    )?;
    row(
        out,
        "… of the pushes in which rapier moves others too (column 1: their share)",
        &|a| pct(a.same_became_true_contact),
        pct(drive.contact_pushes),
    )?;
    row(out, "rapier's newly true statements also made true (recall)", &|a| pct(a.became_true_recall), "—".into())?;
    row(out, "newly true statements rapier also made true (precision)", &|a| pct(a.became_true_precision), "—".into())?;
    Ok(())
}

/// Which figures `hal bench` measures.
#[derive(Clone, Copy, ValueEnum)]
enum BenchSuite {
    /// every figure
    All,
    /// parsing, Ψ, Ω, supervisor
    Language,
    /// 64×64 image observations
    Render,
    /// environment steps and resets on both backends
    World,
    /// the high-level step (T′ = 5 low-level policy passes and pushes) and the flat step (feature `learn`)
    #[cfg(feature = "learn")]
    High,
}

#[allow(clippy::too_many_arguments)]
fn render_command(
    seed: u64,
    setting: RenderSetting,
    scene: Option<PathBuf>,
    camera: RenderCamera,
    size: usize,
    supersample: usize,
    pusher: Option<Vec<f64>>,
    output: &Path,
) -> Result<()> {
    use hal::render::{Camera, RenderOptions, Renderer};
    use rand::SeedableRng;
    let scene = match scene {
        Some(path) => read_scene(&path)?,
        None => {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            match setting {
                RenderSetting::Standard => hal::scene::generate::standard(&mut rng),
                RenderSetting::Diverse => hal::scene::generate::diverse(&mut rng),
            }
        }
    };
    let camera = match camera {
        RenderCamera::Perspective => Camera::reference(),
        RenderCamera::Top => Camera::top_down(),
    };
    let options = RenderOptions { supersampling: supersample, ..RenderOptions::default() };
    let pusher = match pusher.as_deref() {
        None => None,
        Some(&[x, y]) => Some(nalgebra::Point3::new(x, y, options.pusher_radius)),
        Some(p) => return Err(miette!("--pusher takes two numbers X,Y, got {}", p.len())),
    };
    let mut r = Renderer::with_options(camera, size, size, options)?;
    let img = r.render(&scene.objects, pusher)?;
    img.write_png(output)?;
    Ok(())
}
