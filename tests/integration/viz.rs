//! Loggers: the CSV logger's rows read back, the call-order contract, input
//! checks, and (feature `rerun`) a recording written to a temporary `.rrd` and
//! decoded again with rerun's own decoder.

use hal::scene::{Color, Object, Scene, Shape, Size};
use hal::viz::{CsvLogger, ImageView, Logger, NullLogger, PushView, ShapeSizes, StepRecord, TableView, VizError};
use nalgebra::{Point3, Vector2};

fn standard_scene(offset: f64) -> Scene {
    let colors = [Color::Red, Color::Blue, Color::Green, Color::Purple, Color::Cyan];
    Scene::new(
        colors
            .iter()
            .enumerate()
            .map(|(i, &c)| {
                Object::large_rubber(c, Shape::Sphere, Point3::new(-0.4 + 0.2 * i as f64 + offset, 0.1, 0.13))
            })
            .collect(),
    )
    .unwrap()
}

fn diverse_scene() -> Scene {
    let mut small = Object::large_rubber(Color::Yellow, Shape::Cube, Point3::new(0.3, 0.4, 0.055));
    small.size = Size::Small;
    Scene::new(vec![
        Object::large_rubber(Color::Red, Shape::Cube, Point3::new(-0.3, 0.0, 0.11)),
        Object::large_rubber(Color::Gray, Shape::Cylinder, Point3::new(0.0, 0.2, 0.13)),
        Object::large_rubber(Color::Cyan, Shape::Sphere, Point3::new(0.3, -0.1, 0.13)),
        small,
    ])
    .unwrap()
}

const INSTR: &str = "There is a red ball; are there any blue balls to the right of it?";

fn step<'a>(episode: u64, step: u64, scene: &'a Scene, achieved: &'a [&'a str], reward: f64) -> StepRecord<'a> {
    StepRecord {
        episode,
        step,
        scene,
        sizes: ShapeSizes::default(),
        push: Some(PushView {
            start: Point3::new(scene.objects[0].position.x - 0.15, scene.objects[0].position.y, 0.05),
            direction: Vector2::new(1.0, 0.0),
            object: Some(0),
        }),
        instruction: INSTR,
        reward,
        achieved,
        image: None,
    }
}

#[derive(Debug, serde::Deserialize, PartialEq)]
struct StepRow {
    episode: u64,
    step: u64,
    instruction: String,
    reward: f64,
    achieved: usize,
}

#[derive(Debug, serde::Deserialize, PartialEq)]
struct ScalarRow {
    name: String,
    step: u64,
    value: f64,
}

#[test]
fn csv_rows_are_written_and_parse_back() {
    let dir = tempfile::tempdir().unwrap();
    let scene = standard_scene(0.0);
    let achieved = ["There is a red ball; are there any cyan balls right of it?", "a, \"quoted\"; statement"];
    {
        let mut log = CsvLogger::in_dir(dir.path()).unwrap();
        log.begin_episode(0, &TableView::standard()).unwrap();
        log.log_step(&step(0, 0, &scene, &[], 0.0)).unwrap();
        log.log_step(&step(0, 1, &scene, &achieved, 1.0)).unwrap();
        log.begin_episode(1, &TableView::standard()).unwrap();
        log.log_step(&step(1, 2, &scene, &achieved[..1], 0.1 + 0.2)).unwrap();
        log.log_scalar("charts/episode_return", 1, 1.0).unwrap();
        log.log_scalar("losses/td", 2, f64::NAN).unwrap();
        log.flush().unwrap();
    }
    let mut r = csv::Reader::from_path(dir.path().join("steps.csv")).unwrap();
    assert_eq!(r.headers().unwrap(), vec!["episode", "step", "instruction", "reward", "achieved"]);
    let rows: Vec<StepRow> = r.deserialize().map(Result::unwrap).collect();
    let row = |episode, step, reward, achieved| StepRow { episode, step, instruction: INSTR.into(), reward, achieved };
    assert_eq!(rows, vec![row(0, 0, 0.0, 0), row(0, 1, 1.0, 2), row(1, 2, 0.1 + 0.2, 1)]);

    let mut r = csv::Reader::from_path(dir.path().join("scalars.csv")).unwrap();
    assert_eq!(r.headers().unwrap(), vec!["name", "step", "value"]);
    let rows: Vec<ScalarRow> = r.deserialize().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0], ScalarRow { name: "charts/episode_return".into(), step: 1, value: 1.0 });
    assert_eq!((rows[1].name.as_str(), rows[1].step), ("losses/td", 2));
    assert!(rows[1].value.is_nan());
}

#[test]
fn csv_empty_log_has_headers() {
    let log = CsvLogger::from_writers(Vec::new(), Vec::new());
    let (steps, scalars) = log.into_inner().unwrap();
    assert_eq!(String::from_utf8(steps).unwrap(), "episode,step,instruction,reward,achieved\n");
    assert_eq!(String::from_utf8(scalars).unwrap(), "name,step,value\n");
}

#[test]
fn csv_create_in_missing_dir_names_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/dir");
    let err = CsvLogger::in_dir(&missing).unwrap_err();
    assert!(matches!(err, VizError::Io { .. }), "{err:?}");
    assert!(err.to_string().contains("no/such/dir/steps.csv"), "{err}");
}

/// Every call-order and input mistake is refused by both file loggers, with an error naming it.
fn contract_checks(log: &mut dyn Logger) {
    let scene = standard_scene(0.0);
    let e = log.log_step(&step(0, 0, &scene, &[], 0.0)).unwrap_err();
    assert!(matches!(e, VizError::NoEpisode { episode: 0, step: 0 }), "{e:?}");

    let bad_table = TableView { x: (0.6, -0.6), y: (-0.3, 0.7) };
    let e = log.begin_episode(0, &bad_table).unwrap_err();
    assert!(matches!(e, VizError::Table { axis: "x", .. }), "{e:?}");
    assert!(e.to_string().contains("x range (0.6, -0.6)"), "{e}");

    log.begin_episode(3, &TableView::standard()).unwrap();
    let e = log.begin_episode(3, &TableView::standard()).unwrap_err();
    assert!(matches!(e, VizError::EpisodeOrder { previous: 3, got: 3 }), "{e:?}");

    let e = log.log_step(&step(2, 0, &scene, &[], 0.0)).unwrap_err();
    assert!(matches!(e, VizError::EpisodeMismatch { current: 3, got: 2, step: 0 }), "{e:?}");

    log.log_step(&step(3, 10, &scene, &[], 0.0)).unwrap();
    let e = log.log_step(&step(3, 10, &scene, &[], 0.0)).unwrap_err();
    assert!(matches!(e, VizError::StepOrder { previous: 10, got: 10 }), "{e:?}");

    let e = log.log_step(&step(3, 11, &scene, &[], f64::NAN)).unwrap_err();
    assert!(matches!(&e, VizError::NotFinite { step: 11, what, .. } if what == "reward"), "{e:?}");

    let mut moved = scene.clone();
    moved.objects[2].position.y = f64::INFINITY;
    let e = log.log_step(&step(3, 11, &moved, &[], 0.0)).unwrap_err();
    assert!(e.to_string().contains("position of object 2"), "{e}");

    let mut r = step(3, 11, &scene, &[], 0.0);
    r.push.as_mut().unwrap().object = Some(5);
    let e = log.log_step(&r).unwrap_err();
    assert!(matches!(e, VizError::PushObject { step: 11, index: 5, len: 5 }), "{e:?}");

    let pixels = vec![0.5f32; 4 * 4 * 3];
    let mut r = step(3, 11, &scene, &[], 0.0);
    r.image = Some(ImageView { width: 4, height: 3, rgb: &pixels });
    let e = log.log_step(&r).unwrap_err();
    assert!(e.to_string().contains("48 values for 3 × 4 × 3 (expected 36)"), "{e}");

    let mut hot = pixels.clone();
    hot[3 * (4 + 2) + 1] = 1.5;
    r.image = Some(ImageView { width: 4, height: 4, rgb: &hot });
    let e = log.log_step(&r).unwrap_err();
    assert!(e.to_string().contains("value 1.5 at row 1, column 2, channel 1"), "{e}");

    let e = log.log_step(&step(3, u64::MAX, &scene, &[], 0.0)).unwrap_err();
    assert!(matches!(e, VizError::OutOfRange { what: "step", .. }), "{e:?}");

    for (name, reason) in [
        ("", "empty"),
        ("episode_return", "no namespace"),
        ("charts//x", "empty path segment"),
        ("charts/episode return", "character"),
    ] {
        let e = log.log_scalar(name, 0, 1.0).unwrap_err();
        assert!(matches!(e, VizError::MetricName { .. }) && e.to_string().contains(reason), "{name:?}: {e}");
    }

    // A failed call changes nothing: the next valid step is accepted.
    log.log_step(&step(3, 11, &scene, &[], 0.0)).unwrap();
    log.flush().unwrap();
}

#[test]
fn csv_refuses_bad_calls() {
    let mut log = CsvLogger::from_writers(Vec::new(), Vec::new());
    contract_checks(&mut log);
    let (steps, _) = log.into_inner().unwrap();
    // Only the two valid steps were written.
    assert_eq!(String::from_utf8(steps).unwrap().lines().count(), 3);
}

#[test]
fn null_logger_and_fan_out() {
    let scene = standard_scene(0.0);
    let mut null = NullLogger;
    null.log_step(&step(9, 0, &scene, &[], 0.0)).unwrap();

    let mut both: Vec<Box<dyn Logger>> =
        vec![Box::new(CsvLogger::from_writers(Vec::new(), Vec::new())), Box::new(NullLogger)];
    both.begin_episode(0, &TableView::standard()).unwrap();
    both.log_step(&step(0, 0, &scene, &[], 0.0)).unwrap();
    assert!(both.log_step(&step(0, 0, &scene, &[], 0.0)).is_err(), "the CSV logger's order check must propagate");
    both.flush().unwrap();
}

#[test]
fn shape_sizes_default_and_small() {
    let s = ShapeSizes::default();
    assert_eq!(s.half_extents(Shape::Sphere, Size::Large), nalgebra::Vector3::repeat(0.13));
    assert_eq!(s.half_extents(Shape::Cube, Size::Large), nalgebra::Vector3::repeat(0.11));
    // small objects: CLEVR-Robot's small ball has radius 0.07 against 0.13
    let close = |a: nalgebra::Vector3<f64>, b: nalgebra::Vector3<f64>| (a - b).norm() < 1e-12;
    assert!(close(s.half_extents(Shape::Cylinder, Size::Small), nalgebra::Vector3::repeat(0.07)));
    let small_cube = diverse_scene().objects[3];
    assert!(close(s.half_extents(small_cube.shape, small_cube.size), nalgebra::Vector3::repeat(0.11 * 0.07 / 0.13)));
}

#[cfg(feature = "rerun")]
mod rerun_recording {
    use super::*;
    use hal::viz::RerunLogger;
    use rerun::external::re_log_encoding::DecoderApp;
    use rerun::log::{Chunk, LogMsg};
    use std::collections::{BTreeMap, BTreeSet};

    /// Per entity path: the set of `step` times and `episode` times it has data at
    /// (static data is recorded under the key with no times), and the total row count.
    #[derive(Debug, Default)]
    struct Entity {
        steps: BTreeSet<i64>,
        episodes: BTreeSet<i64>,
        rows: usize,
        components: BTreeSet<String>,
    }

    fn read_rrd(path: &std::path::Path) -> BTreeMap<String, Entity> {
        let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
        let mut out: BTreeMap<String, Entity> = BTreeMap::new();
        for msg in DecoderApp::decode_eager(file).expect("the file is an rrd") {
            let LogMsg::ArrowMsg(_, arrow) = msg.expect("every message decodes") else { continue };
            let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
            let path = chunk.entity_path().to_string();
            let e = out.entry(path.trim_start_matches('/').to_string()).or_default();
            e.rows += chunk.num_rows();
            for d in chunk.component_descriptors() {
                e.components.insert(d.component.to_string());
            }
            for (name, col) in chunk.timelines() {
                let set = match name.as_str() {
                    "step" => &mut e.steps,
                    "episode" => &mut e.episodes,
                    _ => continue,
                };
                set.extend(col.times_raw().iter().copied());
            }
        }
        out
    }

    /// `hal rollout --rerun` end to end: the recording of a real rollout holds
    /// the scene, instruction, reward, achieved statements and images at every step.
    #[test]
    fn hal_rollout_writes_a_recording_that_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rollout.rrd");
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_hal"))
            .args(["rollout", "--backend", "kinematic", "--policy", "oracle", "--episodes", "2", "--steps", "10"])
            .args(["--image", "--rerun"])
            .arg(&path)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(stdout.contains("goals per episode over 2 episodes"), "{stdout}");
        let rec = read_rrd(&path);
        let all_steps: BTreeSet<i64> = (0..20).collect();
        for entity in ["world/objects/spheres", "world/push", "instruction", "reward", "observation/image"] {
            let e = rec.get(entity).unwrap_or_else(|| panic!("{entity} missing from {:?}", rec.keys()));
            assert_eq!(e.steps, all_steps, "{entity}");
            assert_eq!(e.episodes, BTreeSet::from([0, 1]), "{entity}");
        }
        assert!(rec.contains_key("achieved"), "the oracle achieves statements: {:?}", rec.keys());
        assert!(rec.keys().any(|k| k.starts_with("charts/goals_per_episode")), "{:?}", rec.keys());
    }

    /// `hal eval low --rerun` records the evaluation episodes of a trained
    /// checkpoint, and prints the same figure as without the recording.
    #[cfg(feature = "learn")]
    #[test]
    fn hal_eval_low_records_its_episodes() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("run");
        let hal = |args: &[&str], extra: &[&std::path::Path]| {
            let out = std::process::Command::new(env!("CARGO_BIN_EXE_hal")).args(args).args(extra).output().unwrap();
            assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
            String::from_utf8_lossy(&out.stdout).into_owned()
        };
        hal(&["train", "low", "--preset", "quick", "--cycles", "3", "--quiet", "--out"], &[&run]);
        let eval = ["eval", "low", "--episodes", "2", "--epsilon", "0.3", "--checkpoint"];
        let plain = hal(&eval, &[&run]);
        let rrd = dir.path().join("eval.rrd");
        let recorded = hal(&[&eval[..], &[run.to_str().unwrap(), "--rerun"]].concat(), &[&rrd]);
        let figure = |s: &str| {
            s.lines().find(|l| l.starts_with("goals per episode")).unwrap().split(" (").next().unwrap().to_string()
        };
        assert_eq!(figure(&plain), figure(&recorded), "{plain}\n{recorded}");
        assert!(plain.contains("a goal renewed when reached or after 10 steps"), "{plain}");
        let success_only = hal(&[&eval[..], &[run.to_str().unwrap(), "--steps-per-goal", "0"]].concat(), &[]);
        assert!(success_only.contains("a goal renewed only when reached"), "{success_only}");
        assert!(recorded.contains("recorded 2 episodes to"), "{recorded}");
        let rec = read_rrd(&rrd);
        for entity in ["world/objects/spheres", "instruction", "reward"] {
            let e = rec.get(entity).unwrap_or_else(|| panic!("{entity} missing from {:?}", rec.keys()));
            assert_eq!(e.steps, (0..200).collect::<BTreeSet<i64>>(), "{entity}");
            assert_eq!(e.episodes, BTreeSet::from([0, 1]), "{entity}");
        }
    }

    #[test]
    fn recording_reads_back_with_entities_and_steps() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rollout.rrd");
        let standard = standard_scene(0.0);
        let pushed = standard_scene(0.05);
        let diverse = diverse_scene();
        let achieved = ["There is a red ball; are there any blue balls right of it?"];
        let pixels: Vec<f32> = (0..8 * 6 * 3).map(|i| (i % 7) as f32 / 6.0).collect();
        {
            let mut log = RerunLogger::save(&path).unwrap();
            log.begin_episode(0, &TableView::standard()).unwrap();
            log.log_step(&step(0, 0, &standard, &[], 0.0)).unwrap();
            let mut r = step(0, 1, &pushed, &achieved, 1.0);
            r.image = Some(ImageView { width: 8, height: 6, rgb: &pixels });
            log.log_step(&r).unwrap();
            let mut r = step(0, 2, &pushed, &[], 0.0);
            r.push = None;
            log.log_step(&r).unwrap();
            log.log_scalar("charts/episode_return", 2, 1.0).unwrap();
            log.begin_episode(1, &TableView::standard()).unwrap();
            log.log_step(&step(1, 3, &diverse, &achieved, 1.0)).unwrap();
            log.log_step(&step(1, 4, &diverse, &[], 0.0)).unwrap();
            log.log_scalar("losses/td", 4, 0.25).unwrap();
            log.flush().unwrap();
        }
        let rec = read_rrd(&path);
        let all_steps: BTreeSet<i64> = (0..5).collect();
        for path in ["world/table", "world/objects/spheres", "instruction", "reward"] {
            let e = rec.get(path).unwrap_or_else(|| panic!("{path} missing from {:?}", rec.keys()));
            assert_eq!(e.steps, all_steps, "{path}");
            assert_eq!(e.episodes, BTreeSet::from([0, 1]), "{path}");
        }
        // Standard scenes have no cubes or cylinders; the diverse episode logs them.
        assert_eq!(rec["world/objects/cubes"].steps, BTreeSet::from([3, 4]));
        assert_eq!(rec["world/objects/cylinders"].steps, BTreeSet::from([3, 4]));
        assert!(rec["world/objects/cylinders"].components.contains("Cylinders3D:lengths"));
        assert!(rec["world/objects/spheres"].components.contains("Ellipsoids3D:half_sizes"));
        // Pusher and arrow: at steps 0, 1, a clear at 2, again at 3, 4.
        assert_eq!(rec["world/push"].steps, all_steps);
        assert!(rec["world/push"].components.contains("Arrows3D:vectors"));
        assert!(rec["world/pusher"].components.iter().any(|c| c.starts_with("Ellipsoids3D:")));
        // Achieved statements only where V_t is non-empty; the image where given, then cleared.
        assert_eq!(rec["achieved"].steps, BTreeSet::from([1, 3]));
        assert!(rec["achieved"].components.contains("TextLog:text"));
        assert_eq!(rec["observation/image"].steps, BTreeSet::from([1, 2]));
        assert!(rec["observation/image"].components.contains("Image:buffer"));
        // Scalars on the step timeline only.
        assert_eq!(rec["charts/episode_return"].steps, BTreeSet::from([2]));
        assert!(rec["charts/episode_return"].episodes.is_empty());
        assert_eq!(rec["losses/td"].steps, BTreeSet::from([4]));
        // View coordinates are static.
        assert!(rec["world"].steps.is_empty() && rec["world"].rows > 0);
        // The number of distinct step times equals the steps logged.
        let mut steps = BTreeSet::new();
        for (p, e) in &rec {
            if !p.starts_with("charts") && !p.starts_with("losses") {
                steps.extend(e.steps.iter().copied());
            }
        }
        assert_eq!(steps.len(), 5);
    }

    #[test]
    fn recording_refuses_bad_calls() {
        let dir = tempfile::tempdir().unwrap();
        let mut log = RerunLogger::save(dir.path().join("bad.rrd")).unwrap();
        contract_checks(&mut log);
        let e = log.log_scalar("world/x", 0, 1.0).unwrap_err();
        assert!(e.to_string().contains("namespace is one of the step entities"), "{e}");
    }

    #[test]
    fn save_into_missing_dir_names_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let err = RerunLogger::save(dir.path().join("missing/out.rrd")).unwrap_err();
        assert!(err.to_string().contains("missing/out.rrd"), "{err}");
    }

    #[test]
    fn connect_refuses_a_malformed_address() {
        let err = RerunLogger::connect(Some("not a url://x y")).unwrap_err();
        assert!(err.to_string().contains("connect to not a url://x y"), "{err}");
    }
}
