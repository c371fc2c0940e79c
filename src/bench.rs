//! `hal bench`: the speed figures of the language layer, measured on this
//! machine and printed beside the reference's (DESIGN §4, reference Python +
//! MuJoCo). Timing lives here, never in tests.

use crate::family::Family;
use crate::scene::{generate, RelationGraph, RelationRule, Scene};
use crate::supervisor::Supervisor;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// One measured figure.
#[derive(Debug, Clone)]
pub struct Figure {
    /// what was measured
    pub name: &'static str,
    /// median time per operation over the measuring rounds
    pub per_op: Duration,
    /// the reference's figure, as text
    pub reference: &'static str,
    /// our target, as text
    pub target: &'static str,
}

/// All figures of one run.
#[derive(Debug, Clone)]
pub struct Report {
    /// the figures
    pub figures: Vec<Figure>,
}

impl Report {
    /// A markdown table.
    pub fn table(&self) -> String {
        let mut s =
            String::from("| operation | hal (median) | per second | target | reference |\n|---|---|---|---|---|\n");
        for f in &self.figures {
            s.push_str(&format!(
                "| {} | {} | {:.0} | {} | {} |\n",
                f.name,
                fmt(f.per_op),
                1.0 / f.per_op.as_secs_f64(),
                f.target,
                f.reference
            ));
        }
        s
    }
}

fn fmt(d: Duration) -> String {
    let ns = d.as_secs_f64() * 1e9;
    if ns < 1e3 {
        format!("{ns:.0} ns")
    } else if ns < 1e6 {
        format!("{:.2} µs", ns / 1e3)
    } else {
        format!("{:.2} ms", ns / 1e6)
    }
}

/// Median over 7 rounds of the time per call of `f` (called `n` times a round,
/// `n` chosen so that all rounds take about `seconds`).
fn measure(seconds: f64, mut f: impl FnMut(usize)) -> Duration {
    let t = Instant::now();
    let mut calls = 0usize;
    while t.elapsed().as_secs_f64() < seconds / 20.0 {
        f(calls);
        calls += 1;
    }
    let per = t.elapsed().as_secs_f64() / calls.max(1) as f64;
    let n = ((seconds / 7.0 / per) as usize).max(1);
    let mut rounds: Vec<f64> = (0..7)
        .map(|_| {
            let t = Instant::now();
            for i in 0..n {
                f(i);
            }
            t.elapsed().as_secs_f64() / n as f64
        })
        .collect();
    rounds.sort_by(|a, b| a.total_cmp(b));
    Duration::from_secs_f64(rounds[3])
}

/// Measure the language layer; `seconds` of measuring per figure.
pub fn language(seconds: f64) -> Report {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let standard = Family::shipped("clevr_standard").expect("ships");
    let diverse = Family::shipped("clevr_diverse").expect("ships");
    let sset = standard.instructions().expect("valid");
    let dset = diverse.instructions().expect("valid");
    let rule = RelationRule::default();
    let scenes: Vec<Scene> = (0..64).map(|_| generate::standard(&mut rng)).collect();
    let dscenes: Vec<Scene> = (0..64).map(|_| generate::diverse(&mut rng)).collect();
    let graphs: Vec<RelationGraph> = scenes.iter().map(|s| RelationGraph::new(s, &rule)).collect();
    let mut sup = Supervisor::new(sset.clone(), rule);
    let mut dsup = Supervisor::new(dset, rule);
    let mut figures = vec![];

    figures.push(Figure {
        name: "Ψ, all 80 standard meanings (every surface form), one scene",
        per_op: measure(seconds, |i| {
            black_box(sup.evaluate(&graphs[i % graphs.len()]).len());
        }),
        target: "≤ 2 µs",
        reference: "4.5 ms (640 statements)",
    });
    sup.reset(&graphs[0]);
    figures.push(Figure {
        name: "supervisor per push step (graph, Ψ after, V_t)",
        per_op: measure(seconds, |i| {
            let g = RelationGraph::new(&scenes[i % scenes.len()], &rule);
            black_box(sup.step(&g).words()[0]);
        }),
        target: "≤ 5 µs",
        reference: "13.5 ms",
    });
    figures.push(Figure {
        name: "Ω, full description of one standard scene",
        per_op: measure(seconds, |i| {
            black_box(sup.describe(&scenes[i % scenes.len()]).len());
        }),
        target: "≤ 20 µs",
        reference: "51 ms",
    });
    figures.push(Figure {
        name: "Ω, full description of one diverse scene (900 meanings)",
        per_op: measure(seconds, |i| {
            black_box(dsup.describe(&dscenes[i % dscenes.len()]).len());
        }),
        target: "≤ 20 µs",
        reference: "—",
    });
    // Parsing: a fixed sample of the standard family's surface forms plus CLEVR questions.
    let mut texts: Vec<&str> = sset.instructions().iter().step_by(97).map(|i| i.text.as_str()).collect();
    texts.extend(CLEVR_SAMPLE);
    let lex = &standard.lexicon;
    figures.push(Figure {
        name: "parse one sentence (text → typed program)",
        per_op: measure(seconds, |i| {
            black_box(crate::lang::parse_with(texts[i % texts.len()], lex).is_ok());
        }),
        target: "≥ 200,000 / s",
        reference: "—",
    });
    Report { figures }
}

/// A few CLEVR questions of several families, for the parsing figure.
const CLEVR_SAMPLE: &[&str] = &[
    "How many small things are either red cubes or metal cylinders?",
    "What color is the cylinder left of the red ball?",
    "There is a gray block; what is its size?",
    "Are there an equal number of cubes that are left of the sphere and cylinders?",
    "Is there anything else that is made of the same material as the ball?",
    "What number of cylinders are both left of the red ball and behind the cube?",
    "Do the large metal sphere and the cyan thing have the same shape?",
    "Is the number of tiny rubber things greater than the number of blocks?",
];

/// Measure the world and the low-level environment on both backends;
/// `seconds` of measuring per figure.
pub fn world(seconds: f64) -> Report {
    use crate::env::{LowLevelConfig, LowLevelEnv};
    use crate::world::{World, WorldConfig};
    use hal_kinematic::{KinematicBackend, KinematicConfig};
    use hal_rapier::RapierBackend;
    use rand::Rng;

    fn env<B: hal_physics::Backend>(backend: B) -> LowLevelEnv<B> {
        let world = World::new(backend, WorldConfig::default()).expect("the default world");
        let set = Family::shipped("clevr_standard").expect("ships").instructions().expect("valid");
        LowLevelEnv::new(world, Supervisor::new(set, RelationRule::default()), LowLevelConfig::default())
    }
    fn stepping<B: hal_physics::Backend>(env: &mut LowLevelEnv<B>, seconds: f64) -> Duration {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut episode = 0;
        measure(seconds, |_| {
            // episodes of 100 steps: the step after the last one fails, and we reset
            let a = rng.random_range(0..env.num_actions());
            match env.step(a) {
                Ok(s) => {
                    black_box(s.reward);
                }
                Err(_) => {
                    episode += 1;
                    env.reset(episode);
                }
            }
        })
    }
    let mut kin = env(KinematicBackend::new(KinematicConfig::default()));
    let mut rap = env(RapierBackend::default());
    let mut figures = vec![];
    figures.push(Figure {
        name: "push step with supervisor, kinematic (env.step: push, Ψ, V_t, obs; resets amortised)",
        per_op: stepping(&mut kin, seconds),
        target: "≥ 200,000 / s",
        reference: "13–14 ms (72–77 / s)",
    });
    figures.push(Figure {
        name: "push step with supervisor, rapier",
        per_op: stepping(&mut rap, seconds),
        target: "≥ 2,000 / s",
        reference: "13–14 ms (72–77 / s)",
    });
    let mut w = World::new(RapierBackend::default(), WorldConfig::default()).expect("the default world");
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    figures.push(Figure {
        name: "push step, physics only, rapier",
        per_op: measure(seconds, |i| {
            if i % 100 == 0 {
                w.reset(i as u64).expect("reset");
            }
            black_box(w.step(rng.random_range(0..40)).expect("valid action").displacement[0]);
        }),
        target: "—",
        reference: "1.1 ms",
    });
    figures.push(Figure {
        name: "reset (world, supervisor, goal), kinematic",
        per_op: measure(seconds, |i| {
            black_box(kin.reset(i as u64).0.state[0]);
        }),
        target: "≤ 50 µs",
        reference: "65–73 ms",
    });
    figures.push(Figure {
        name: "reset (world, supervisor, goal), rapier",
        per_op: measure(seconds, |i| {
            black_box(rap.reset(i as u64).0.state[0]);
        }),
        target: "≤ 1 ms",
        reference: "65–73 ms",
    });
    Report { figures }
}
