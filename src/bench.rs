//! `hal bench`: the speed figures of the language layer, measured on this
//! machine and printed beside the reference's (docs/design.md §4, reference Python +
//! MuJoCo). Timing lives here, never in tests.

use crate::family::Family;
use crate::scene::{generate, RelationGraph, RelationRule, Scene};
use crate::supervisor::Supervisor;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// One measured figure.
#[derive(Debug, Clone)]
pub struct Figure {
    /// what was measured
    pub name: &'static str,
    /// time per operation over the measuring rounds
    pub timing: Timing,
    /// the reference's figure, as text
    pub reference: &'static str,
    /// our target, as text
    pub target: &'static str,
}

/// Median time per operation, by the wall clock and by the measuring
/// thread's CPU clock.
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    /// wall-clock time per operation (median round)
    pub wall: Duration,
    /// CPU time of the measuring thread per operation (median round), where
    /// the OS tells it (Linux: `/proc/thread-self/schedstat`). On a shared
    /// machine the wall clock also counts the time the thread waited for a
    /// core; this does not (it still counts slow-downs from sharing caches
    /// and cores with other work).
    pub cpu: Option<Duration>,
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
        let mut s = String::from(
            "| operation | hal (median) | per second | CPU time (per second) | target | reference |\n\
             |---|---|---|---|---|---|\n",
        );
        for f in &self.figures {
            let cpu = f.timing.cpu.map_or("—".to_string(), |c| format!("{} ({:.0})", fmt(c), 1.0 / c.as_secs_f64()));
            s.push_str(&format!(
                "| {} | {} | {:.0} | {} | {} | {} |\n",
                f.name,
                fmt(f.timing.wall),
                1.0 / f.timing.wall.as_secs_f64(),
                cpu,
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

/// CPU time consumed by this thread so far, in nanoseconds (Linux only).
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// Median over 7 rounds of the time per call of `f` (called `n` times a round,
/// `n` chosen so that all rounds take about `seconds`), by wall clock and by
/// thread CPU clock (each its own median).
pub fn measure(seconds: f64, mut f: impl FnMut(usize)) -> Timing {
    let t = Instant::now();
    let mut calls = 0usize;
    while t.elapsed().as_secs_f64() < seconds / 20.0 {
        f(calls);
        calls += 1;
    }
    let per = t.elapsed().as_secs_f64() / calls.max(1) as f64;
    let n = ((seconds / 7.0 / per) as usize).max(1);
    let mut wall = Vec::with_capacity(7);
    let mut cpu = Vec::with_capacity(7);
    for _ in 0..7 {
        let c0 = thread_cpu_ns();
        let t = Instant::now();
        for i in 0..n {
            f(i);
        }
        wall.push(t.elapsed().as_secs_f64() / n as f64);
        if let (Some(a), Some(b)) = (c0, thread_cpu_ns()) {
            cpu.push(b.saturating_sub(a) as f64 * 1e-9 / n as f64);
        }
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        Duration::from_secs_f64(v[v.len() / 2])
    };
    Timing { wall: median(wall), cpu: (cpu.len() == 7).then(|| median(cpu)) }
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
    let mut dsup = Supervisor::new(dset.clone(), rule);
    let mut figures = vec![];

    figures.push(Figure {
        name: "Ψ, all 80 standard meanings (every surface form), one scene",
        timing: measure(seconds, |i| {
            black_box(sup.evaluate(&graphs[i % graphs.len()]).len());
        }),
        target: "≤ 2 µs",
        reference: "4.5 ms (640 statements)",
    });
    sup.reset(&graphs[0]);
    figures.push(Figure {
        name: "supervisor per push step (graph, Ψ after, V_t)",
        timing: measure(seconds, |i| {
            let g = RelationGraph::new(&scenes[i % scenes.len()], &rule);
            black_box(sup.step(&g).words()[0]);
        }),
        target: "≤ 5 µs",
        reference: "13.5 ms",
    });
    figures.push(Figure {
        name: "Ω, full description of one standard scene",
        timing: measure(seconds, |i| {
            black_box(sup.describe(&scenes[i % scenes.len()]).expect("standard scenes are large and rubber").len());
        }),
        target: "≤ 20 µs",
        reference: "51 ms",
    });
    figures.push(Figure {
        name: "Ω, full description of one diverse scene (900 meanings)",
        timing: measure(seconds, |i| {
            black_box(dsup.describe(&dscenes[i % dscenes.len()]).expect("diverse scenes are large and rubber").len());
        }),
        target: "≤ 20 µs",
        reference: "—",
    });
    // Parsing: a fixed sample of the shipped families' surface forms.
    let texts: Vec<&str> = sset
        .instructions()
        .iter()
        .step_by(97)
        .chain(dset.instructions().iter().step_by(7))
        .map(|i| i.text.as_str())
        .collect();
    let lex = &standard.lexicon;
    figures.push(Figure {
        name: "parse one sentence (clevr_standard + clevr_diverse forms → typed program)",
        timing: measure(seconds, |i| {
            black_box(crate::lang::parse_with(texts[i % texts.len()], lex).is_ok());
        }),
        target: "≥ 200,000 / s",
        reference: "—",
    });
    // Parse + answer: CLEVR questions of every kind on CLEVR-like scenes.
    // The questions are fixed and the scenes random, so about a third of the
    // (question, scene) pairs have an answer (211 of 576 in one sample of 16 scenes); the
    // rest stop at a `unique` that matches no or several objects — questions
    // CLEVR's generator would not have asked of that scene. Evaluation is a
    // small part of the figure either way (parsing alone: ~0.2 µs less).
    let clevr_lex = &Family::clevr().lexicon;
    let clevr_rule = RelationRule::clevr();
    let cgraphs: Vec<RelationGraph> =
        (0..16).map(|_| RelationGraph::new(&clevr_scene(&mut rng), &clevr_rule)).collect();
    figures.push(Figure {
        name: "parse + answer one CLEVR question (mixed families, CLEVR-like scene)",
        timing: measure(seconds, |i| {
            let q = CLEVR_QUESTIONS[i % CLEVR_QUESTIONS.len()];
            let p = crate::lang::parse_with(q, clevr_lex).expect("bench questions parse");
            black_box(p.eval(&cgraphs[i % cgraphs.len()]).ok());
        }),
        target: "≥ 300,000 / s",
        reference: "CLEVR engine: 14 µs to execute a built program",
    });
    Report { figures }
}

/// Measure the renderer: one 64×64 frame of five objects (2×2 supersampled),
/// the image observation (a 2,000 steps/s image step leaves 500 µs);
/// `seconds` of measuring per figure.
pub fn render(seconds: f64) -> Report {
    use crate::render::{Camera, Image, Renderer};
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let scenes: Vec<Scene> = (0..64).map(|_| generate::standard(&mut rng)).collect();
    let dscenes: Vec<Scene> = (0..64).map(|_| generate::diverse(&mut rng)).collect();
    let mut image = Image::new(64, 64);
    let cases: [(&'static str, Camera, &[Scene]); 3] = [
        ("render 64×64 perspective, 5 objects", Camera::reference(), &scenes),
        ("render 64×64 top-down, 5 objects", Camera::top_down(), &scenes),
        ("render 64×64 perspective, 5 objects (cubes, cylinders)", Camera::reference(), &dscenes),
    ];
    let figures = cases
        .into_iter()
        .map(|(name, camera, scenes)| {
            let mut r = Renderer::new(camera, 64, 64).expect("valid size");
            Figure {
                name,
                timing: measure(seconds, |i| {
                    r.render_into(&scenes[i % scenes.len()].objects, None, &mut image).expect("finite");
                    black_box(image.data()[0]);
                }),
                target: "≤ 150 µs",
                reference: "— (whole step with 64×64 image: 48–52 ms)",
            }
        })
        .collect();
    Report { figures }
}

/// A CLEVR-like scene: 3 to 10 objects with every attribute drawn from the
/// CLEVR v1.0 vocabulary, on CLEVR's ground plane (x, y in [−3, 3]) at least
/// 0.5 apart, for the CLEVR relation rule.
pub fn clevr_scene(rng: &mut impl Rng) -> Scene {
    use crate::scene::{Color, Material, Object, Shape, Size};
    let n = rng.random_range(3..=10);
    let mut objects: Vec<Object> = Vec::with_capacity(n);
    while objects.len() < n {
        let (x, y) = (rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0));
        if objects.iter().any(|o| (o.position.x - x).hypot(o.position.y - y) < 0.5) {
            continue;
        }
        let size = Size::ALL[rng.random_range(0..Size::ALL.len())];
        let z = if size == Size::Large { 0.7 } else { 0.35 };
        objects.push(Object {
            color: Color::ALL[rng.random_range(0..Color::ALL.len())],
            shape: Shape::ALL[rng.random_range(0..Shape::ALL.len())],
            size,
            material: Material::ALL[rng.random_range(0..Material::ALL.len())],
            position: nalgebra::Point3::new(x, y, z),
        });
    }
    Scene::new(objects).expect("finite positions, at most 10 objects")
}

/// A fixed mix of CLEVR questions in the phrasings of its templates
/// (docs/clevr_templates.md): zero-, one-, two- and three-hop; and/or;
/// same_*; attribute and integer comparison; count, exist, query.
pub const CLEVR_QUESTIONS: &[&str] = &[
    // zero hop
    "How many small things are there?",
    "Are there any large metal cylinders?",
    "Are any yellow matte balls visible?",
    "What color is the large rubber cube?",
    "What is the shape of the small gray thing?",
    "The tiny metal sphere is what color?",
    "What is the big blue object made of?",
    "How big is the purple cylinder?",
    // one hop
    "There is a gray block; what is its size?",
    "What number of cylinders are left of the red ball?",
    "Are there any rubber things in front of the small cube?",
    "What color is the cylinder left of the red ball?",
    "There is a large sphere behind the cyan cube; what material is it?",
    // two and three hops
    "What size is the cube that is behind the sphere left of the green cylinder?",
    "How many spheres are in front of the cube that is right of the small cylinder?",
    "There is a thing right of the metal sphere that is behind the brown cube; what shape is it?",
    "What is the color of the thing that is left of the cube behind the sphere in front of the yellow cylinder?",
    // and / or
    "What number of cylinders are both left of the red ball and behind the cube?",
    "Are there any spheres that are both in front of the red cube and right of the cylinder?",
    "How many small things are either red cubes or metal cylinders?",
    "How many things are big spheres or small cylinders?",
    // same_*
    "Is there anything else that is made of the same material as the ball?",
    "How many other things are the same shape as the large red object?",
    "Are there any other cubes of the same color as the small sphere?",
    "What number of other objects are there of the same size as the gray cylinder?",
    // attribute comparison
    "Do the large metal sphere and the cyan thing have the same shape?",
    "Is the cube the same color as the small sphere?",
    "Is the material of the red cylinder the same as the big cube?",
    "Are the gray cube and the blue sphere made of the same material?",
    "Is the big thing to the right of the blue metallic cube made of the same material as the tiny gray object?",
    "There is a small sphere; does it have the same size as the green thing?",
    // integer comparison
    "Are there an equal number of cubes that are left of the sphere and cylinders?",
    "Is the number of tiny rubber things greater than the number of blocks?",
    "Are there fewer metal cylinders than red spheres?",
    "Are there more big things than small cylinders?",
    "Is the number of cyan cubes less than the number of rubber spheres?",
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
        env_with(backend, LowLevelConfig::default())
    }
    fn env_with<B: hal_physics::Backend>(backend: B, config: LowLevelConfig) -> LowLevelEnv<B> {
        let world = World::new(backend, WorldConfig::default()).expect("the default world");
        let set = Family::shipped("clevr_standard").expect("ships").instructions().expect("valid");
        LowLevelEnv::new(world, Supervisor::new(set, RelationRule::default()), config)
    }
    fn stepping<B: hal_physics::Backend>(env: &mut LowLevelEnv<B>, seconds: f64) -> Timing {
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
        timing: stepping(&mut kin, seconds),
        target: "≥ 200,000 / s",
        reference: "13–14 ms (72–77 / s)",
    });
    figures.push(Figure {
        name: "push step with supervisor, rapier",
        timing: stepping(&mut rap, seconds),
        target: "≥ 2,000 / s",
        reference: "13–14 ms (72–77 / s)",
    });
    let image = LowLevelConfig { image: Some(Default::default()), ..LowLevelConfig::default() };
    figures.push(Figure {
        name: "step with 64×64 image observation, kinematic",
        timing: stepping(&mut env_with(KinematicBackend::new(KinematicConfig::default()), image.clone()), seconds),
        target: "≥ 2,000 / s",
        reference: "48–52 ms (19–21 / s)",
    });
    figures.push(Figure {
        name: "step with 64×64 image observation, rapier",
        timing: stepping(&mut env_with(RapierBackend::default(), image), seconds),
        target: "≥ 2,000 / s",
        reference: "48–52 ms (19–21 / s)",
    });
    let mut w = World::new(RapierBackend::default(), WorldConfig::default()).expect("the default world");
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    figures.push(Figure {
        name: "push step, physics only, rapier",
        timing: measure(seconds, |i| {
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
        timing: measure(seconds, |i| {
            black_box(kin.reset(i as u64).0.state[0]);
        }),
        target: "≤ 50 µs",
        reference: "65–73 ms",
    });
    figures.push(Figure {
        name: "reset (world, supervisor, goal), rapier",
        timing: measure(seconds, |i| {
            black_box(rap.reset(i as u64).0.state[0]);
        }),
        target: "≤ 1 ms",
        reference: "65–73 ms",
    });
    Report { figures }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The benchmark only means something if its questions are in the language.
    #[test]
    fn every_bench_question_parses() {
        for q in CLEVR_QUESTIONS {
            if let Err(e) = crate::lang::parse(q) {
                panic!("`{q}`: {e}");
            }
        }
    }

    #[test]
    fn clevr_scenes_are_seeded() {
        let a = clevr_scene(&mut ChaCha8Rng::seed_from_u64(3));
        let b = clevr_scene(&mut ChaCha8Rng::seed_from_u64(3));
        assert_eq!(a.to_json(), b.to_json());
        assert!((3..=10).contains(&a.len()));
    }
}
