//! [`RerunLogger`]: rollouts as rerun recordings (feature `rerun`, rerun 0.36.3).
//!
//! A recording is written to an `.rrd` file ([`RerunLogger::save`]) or streamed
//! over gRPC to a running viewer ([`RerunLogger::connect`]); either opens in the
//! stock viewer (`pip install rerun-sdk==0.36.3`, `rerun out.rrd`).
//!
//! # Timelines
//!
//! * `step`: the global environment step ([`StepRecord::step`]); scalars from
//!   [`Logger::log_scalar`] use the same timeline with the step they are given.
//! * `episode`: the episode of the step ([`StepRecord::episode`]).
//!
//! # Entity paths
//!
//! | path | archetype | logged |
//! |---|---|---|
//! | `world` | `ViewCoordinates` (right-handed, z up) | once, static |
//! | `world/table` | `Boxes3D`: a 2 cm grey slab whose top face is the table plane z = 0 | every step |
//! | `world/objects/spheres` | `Ellipsoids3D`, solid, CLEVR colours, labels `"<i> <colour> sphere"` | every step |
//! | `world/objects/cubes` | `Boxes3D` (axis-aligned), likewise | every step |
//! | `world/objects/cylinders` | `Cylinders3D` (axis +z), likewise | every step |
//! | `world/pusher` | `Ellipsoids3D`: the white pusher sphere (r 0.05) at its start point | steps with a push |
//! | `world/push` | `Arrows3D` from the pusher start along the push direction (0.3 m per unit) | steps with a push |
//! | `instruction` | `TextDocument`: the current instruction | every step |
//! | `reward` | `Scalars` | every step |
//! | `achieved` | `TextLog`: one entry per statement of the achieved set V_t | steps where V_t ≠ ∅ |
//! | `observation/image` | `Image` (RGB, 8 bit) | steps with an image |
//! | `<namespace>/<name>` (e.g. `charts/episode_return`) | `Scalars` | each `log_scalar` |
//! | `high/instruction` | `TextDocument`: the high level's current instruction (task rollouts) | every high-level step |
//! | `high/log` | `TextLog`: one entry per high-level step, `t: <instruction>` | every high-level step |
//! | `task/constraints` | `TextDocument`: each constraint with ✔ (holds) or ✘ | after every high-level step |
//! | `task/reward`, `task/holding` | `Scalars`: the task's reward; how many constraints hold | after every high-level step |
//!
//! Task rollouts ([`super::TaskLogger`]) add the `high_step`
//! timeline: the high-level step, which the low-level steps under an
//! instruction share. Every recording starts with a default layout (a
//! blueprint): the 3-D scene beside the instruction, the reward and the
//! achieved statements, or for task rollouts the instruction, the
//! constraints, the task reward and the instructions given so far. Object
//! labels are hidden by default (they overlapped where objects touch); the
//! colour names the object, the push arrow's label names the pushed one, and
//! the viewer shows an object's label on hover. The SDK (0.36) offers no
//! default camera for a 3-D view from Rust, so the viewer frames the scene
//! itself.
//!
//! Objects are grouped by shape rather than given one entity each, because the
//! diverse setting changes the shapes between episodes and an entity keeps its
//! archetype; a shape group with no member in a step is cleared (`Clear`), as
//! are the pusher, the arrow and the image when a step has none after one that
//! had. Metric names may not start with one of the top-level paths above.

use super::{check_scalar_step, object_rgb, validate_metric_name, Logger, Sequencer, StepRecord, TableView, VizError};
use crate::scene::Shape;
use ::rerun::{
    Arrows3D, Boxes3D, Clear, Color, Cylinders3D, Ellipsoids3D, FillMode, Image, RecordingStream,
    RecordingStreamBuilder, Scalars, TextDocument, TextLog, TextLogLevel, ViewCoordinates,
};

/// Application id of hal's recordings (the viewer groups recordings by it).
pub const APPLICATION_ID: &str = "hal";

/// Length of the push arrow per unit of push direction (metres).
pub const PUSH_ARROW_LENGTH: f64 = 0.3;

/// Radius of the pusher sphere (docs/design.md §3).
pub const PUSHER_RADIUS: f64 = 0.05;

/// Thickness of the drawn table slab (metres).
const TABLE_THICKNESS: f64 = 0.02;

/// Top-level entity paths owned by the step data; metric names may not use them.
const RESERVED: [&str; 7] = ["world", "instruction", "reward", "achieved", "observation", "high", "task"];

const TABLE_RGB: [u8; 3] = [128, 128, 128];
const PUSHER_RGB: [u8; 3] = [240, 240, 240];
const ARROW_RGB: [u8; 3] = [255, 200, 0];

/// Records rollouts for the rerun viewer; see the module docs for the entity paths.
pub struct RerunLogger {
    rec: RecordingStream,
    seq: Sequencer,
    table: TableView,
    /// which optional entities hold data that a step without them must clear
    shown: Shown,
}

#[derive(Default)]
struct Shown {
    spheres: bool,
    cubes: bool,
    cylinders: bool,
    push: bool,
    image: bool,
}

impl std::fmt::Debug for RerunLogger {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RerunLogger").field("seq", &self.seq).field("table", &self.table).finish_non_exhaustive()
    }
}

fn to_f32(v: impl IntoIterator<Item = f64>) -> [f32; 3] {
    let mut out = [0.0f32; 3];
    for (o, x) in out.iter_mut().zip(v) {
        *o = x as f32;
    }
    out
}

/// The SDK's builder, always enabled: asking for a recording is the switch,
/// so the SDK's `RERUN=off` environment variable must not silently empty it.
fn builder() -> RecordingStreamBuilder {
    RecordingStreamBuilder::new(APPLICATION_ID).enabled(true)
}

fn color(rgb: [u8; 3]) -> Color {
    Color::from_rgb(rgb[0], rgb[1], rgb[2])
}

impl RerunLogger {
    /// Records into an `.rrd` file (created or truncated now; written in the background).
    pub fn save(path: impl AsRef<std::path::Path>) -> Result<RerunLogger, VizError> {
        let path = path.as_ref();
        let mut builder = builder();
        if let Some(stem) = path.file_stem() {
            builder = builder.recording_name(stem.to_string_lossy());
        }
        let rec = builder
            .save(path)
            .map_err(|source| VizError::Rerun { action: format!("create recording {}", path.display()), source })?;
        RerunLogger::from_stream(rec)
    }

    /// Streams to a running viewer over gRPC. `addr` is `host:port` (e.g.
    /// `127.0.0.1:9876`) or a full `rerun+http://…/proxy` URL; `None` is the
    /// viewer's default, `rerun+http://127.0.0.1:9876/proxy`. The SDK connects
    /// in the background and buffers until the viewer answers, so a missing
    /// viewer is not an error here: [`Logger::flush`] reports it (after about
    /// 5 s: "gRPC has been unable to connect for 5s").
    pub fn connect(addr: Option<&str>) -> Result<RerunLogger, VizError> {
        let url = match addr {
            None => format!("rerun+http://127.0.0.1:{}/proxy", ::rerun::DEFAULT_SERVER_PORT),
            Some(a) if a.contains("://") => a.to_string(),
            Some(a) => format!("rerun+http://{a}/proxy"),
        };
        let rec = builder()
            .connect_grpc_opts(url.clone())
            .map_err(|source| VizError::Rerun { action: format!("connect to {url}"), source })?;
        RerunLogger::from_stream(rec)
    }

    /// Wraps an existing recording stream (any sink the SDK offers).
    pub fn from_stream(rec: RecordingStream) -> Result<RerunLogger, VizError> {
        rec.log_static("world", &ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(|source| VizError::Rerun { action: "log the world's view coordinates".into(), source })?;
        Ok(RerunLogger { rec, seq: Sequencer::default(), table: TableView::standard(), shown: Shown::default() })
    }

    /// Sends the default layout of a task rollout (see the module docs).
    pub fn send_task_blueprint(&self) -> Result<(), VizError> {
        use ::rerun::blueprint::{TextDocumentView, TextLogView, TimeSeriesView};
        self.send_blueprint(
            "the task layout",
            vec![
                TextDocumentView::new("instruction").with_origin("high/instruction").into(),
                TextDocumentView::new("constraints").with_origin("task/constraints").into(),
                TimeSeriesView::new("task reward").with_origin("task").into(),
                TextLogView::new("instructions given").with_origin("high/log").into(),
            ],
        )
    }

    /// Sends the default layout of a low-level rollout (see the module docs).
    pub fn send_rollout_blueprint(&self) -> Result<(), VizError> {
        use ::rerun::blueprint::{Spatial2DView, TextDocumentView, TextLogView, TimeSeriesView};
        self.send_blueprint(
            "the rollout layout",
            vec![
                TextDocumentView::new("instruction").with_origin("instruction").into(),
                TimeSeriesView::new("reward").with_origin("reward").into(),
                TextLogView::new("achieved (V_t)").with_origin("achieved").into(),
                Spatial2DView::new("image observation").with_origin("observation").into(),
            ],
        )
    }

    /// The 3-D scene on the left (3/5 of the width), `side` stacked on the right.
    fn send_blueprint(&self, what: &str, side: Vec<::rerun::blueprint::ContainerLike>) -> Result<(), VizError> {
        use ::rerun::blueprint::{Blueprint, BlueprintActivation, Horizontal, Spatial3DView, Vertical};
        let side = Vertical::new(side).with_row_shares([1.0, 2.0, 2.0, 2.0]);
        let root = Horizontal::new([Spatial3DView::new("scene").with_origin("world").into(), side.into()])
            .with_column_shares([3.0, 2.0]);
        Blueprint::new(root)
            .send(&self.rec, BlueprintActivation { make_active: true, make_default: true })
            .map_err(|source| VizError::Rerun { action: format!("send {what}"), source })
    }

    /// The underlying recording stream, e.g. to log extra entities.
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    fn log(&self, path: &str, what: &impl ::rerun::AsComponents) -> Result<(), VizError> {
        self.rec.log(path, what).map_err(|source| VizError::Rerun { action: format!("log {path}"), source })
    }

    /// Logs `batch` at `path` when there is something to show, otherwise
    /// clears what an earlier step left there.
    fn log_or_clear(
        &self,
        path: &str,
        shown: &mut bool,
        batch: Option<&impl ::rerun::AsComponents>,
    ) -> Result<(), VizError> {
        match batch {
            Some(b) => {
                self.log(path, b)?;
                *shown = true;
            }
            None if *shown => {
                self.log(path, &Clear::flat())?;
                *shown = false;
            }
            None => {}
        }
        Ok(())
    }

    fn log_objects(&mut self, r: &StepRecord<'_>) -> Result<(), VizError> {
        #[derive(Default)]
        struct Group {
            centers: Vec<[f32; 3]>,
            half: Vec<[f32; 3]>,
            colors: Vec<Color>,
            labels: Vec<String>,
        }
        let mut groups: [Group; 3] = Default::default();
        for (i, o) in r.scene.objects.iter().enumerate() {
            let g = &mut groups[match o.shape {
                Shape::Sphere => 0,
                Shape::Cube => 1,
                Shape::Cylinder => 2,
            }];
            g.centers.push(to_f32(o.position.iter().copied()));
            g.half.push(to_f32(r.sizes.half_extents(o.shape, o.size).iter().copied()));
            g.colors.push(color(object_rgb(o.color)));
            g.labels.push(format!("{i} {} {}", o.color, o.shape));
        }
        let [spheres, cubes, cylinders] = groups;
        let mut shown = std::mem::take(&mut self.shown);
        let result = (|| {
            let spheres = (!spheres.centers.is_empty()).then(|| {
                Ellipsoids3D::from_centers_and_half_sizes(spheres.centers, spheres.half)
                    .with_colors(spheres.colors)
                    .with_labels(spheres.labels)
                    .with_show_labels(false)
                    .with_fill_mode(FillMode::Solid)
            });
            self.log_or_clear("world/objects/spheres", &mut shown.spheres, spheres.as_ref())?;
            let cubes = (!cubes.centers.is_empty()).then(|| {
                Boxes3D::from_centers_and_half_sizes(cubes.centers, cubes.half)
                    .with_colors(cubes.colors)
                    .with_labels(cubes.labels)
                    .with_show_labels(false)
                    .with_fill_mode(FillMode::Solid)
            });
            self.log_or_clear("world/objects/cubes", &mut shown.cubes, cubes.as_ref())?;
            let cylinders = (!cylinders.centers.is_empty()).then(|| {
                let lengths: Vec<f32> = cylinders.half.iter().map(|h| 2.0 * h[2]).collect();
                let radii: Vec<f32> = cylinders.half.iter().map(|h| h[0]).collect();
                Cylinders3D::from_lengths_and_radii(lengths, radii)
                    .with_centers(cylinders.centers)
                    .with_colors(cylinders.colors)
                    .with_labels(cylinders.labels)
                    .with_show_labels(false)
                    .with_fill_mode(FillMode::Solid)
            });
            self.log_or_clear("world/objects/cylinders", &mut shown.cylinders, cylinders.as_ref())
        })();
        self.shown = shown;
        result
    }

    fn log_push(&mut self, r: &StepRecord<'_>) -> Result<(), VizError> {
        let mut shown = self.shown.push;
        let result = match &r.push {
            Some(p) => {
                let start = to_f32(p.start.iter().copied());
                let vector = to_f32([p.direction.x * PUSH_ARROW_LENGTH, p.direction.y * PUSH_ARROW_LENGTH, 0.0]);
                let label = match p.object {
                    Some(k) => {
                        let o = &r.scene.objects[k];
                        format!("push {k} {} {} ({:+.2}, {:+.2})", o.color, o.shape, p.direction.x, p.direction.y)
                    }
                    None => format!("push ({:+.2}, {:+.2})", p.direction.x, p.direction.y),
                };
                let pusher = Ellipsoids3D::from_centers_and_radii([start], [PUSHER_RADIUS as f32])
                    .with_colors([color(PUSHER_RGB)])
                    .with_fill_mode(FillMode::Solid);
                let arrow = Arrows3D::from_vectors([vector])
                    .with_origins([start])
                    .with_colors([color(ARROW_RGB)])
                    .with_labels([label]);
                self.log("world/pusher", &pusher).and_then(|()| self.log("world/push", &arrow)).map(|()| shown = true)
            }
            None if shown => self
                .log("world/pusher", &Clear::flat())
                .and_then(|()| self.log("world/push", &Clear::flat()))
                .map(|()| shown = false),
            None => Ok(()),
        };
        self.shown.push = shown;
        result
    }
}

impl Logger for RerunLogger {
    fn begin_episode(&mut self, episode: u64, table: &TableView) -> Result<(), VizError> {
        table.validate()?;
        self.seq.begin(episode)?;
        self.table = *table;
        Ok(())
    }

    fn log_step(&mut self, r: &StepRecord<'_>) -> Result<(), VizError> {
        self.seq.step(r)?;
        // `validate` (in `seq.step`) has checked that both fit an i64 sequence time.
        self.rec.set_time_sequence("step", r.step as i64);
        self.rec.set_time_sequence("episode", r.episode as i64);

        let t = self.table;
        let table = Boxes3D::from_centers_and_half_sizes(
            [to_f32([(t.x.0 + t.x.1) / 2.0, (t.y.0 + t.y.1) / 2.0, -TABLE_THICKNESS / 2.0])],
            [to_f32([(t.x.1 - t.x.0) / 2.0, (t.y.1 - t.y.0) / 2.0, TABLE_THICKNESS / 2.0])],
        )
        .with_colors([color(TABLE_RGB)])
        .with_fill_mode(FillMode::Solid);
        self.log("world/table", &table)?;
        self.log_objects(r)?;
        self.log_push(r)?;
        self.log("instruction", &TextDocument::new(r.instruction))?;
        self.log("reward", &Scalars::new([r.reward]))?;
        for s in r.achieved {
            self.log("achieved", &TextLog::new(*s).with_level(TextLogLevel::INFO))?;
        }
        let mut shown = self.shown.image;
        let image = r.image.map(|img| Image::from_rgb24(img.to_rgb8(), [img.width as u32, img.height as u32]));
        let result = self.log_or_clear("observation/image", &mut shown, image.as_ref());
        self.shown.image = shown;
        result
    }

    fn log_scalar(&mut self, name: &str, step: u64, value: f64) -> Result<(), VizError> {
        validate_metric_name(name)?;
        check_scalar_step(step)?;
        let top = name.split('/').next().unwrap_or_default();
        if RESERVED.contains(&top) {
            return Err(VizError::MetricName {
                name: name.to_string(),
                reason: "its namespace is one of the step entities (world, instruction, reward, achieved, observation, high, task)",
            });
        }
        self.rec.reset_time();
        self.rec.set_time_sequence("step", step as i64);
        self.log(name, &Scalars::new([value]))
    }

    fn flush(&mut self) -> Result<(), VizError> {
        self.rec.flush_blocking().map_err(|source| VizError::RerunFlush { source })
    }
}

impl super::TaskLogger for RerunLogger {
    /// Starts a high-level step: sets the `high_step` timeline and logs the
    /// instruction (before the step's low-level [`Logger::log_step`]s).
    fn begin_task_step(&mut self, high_step: u64, t: u32, action: &str) -> Result<(), VizError> {
        super::check_scalar_step(high_step)?;
        self.rec.set_time_sequence("high_step", high_step as i64);
        self.log("high/instruction", &TextDocument::new(action))?;
        self.log("high/log", &TextLog::new(format!("{t}: {action}")).with_level(TextLogLevel::INFO))
    }

    /// Ends a high-level step: the constraints after it, the task reward and
    /// how many constraints hold.
    fn log_task_step(&mut self, r: &super::TaskRecord<'_>) -> Result<(), VizError> {
        super::check_scalar_step(r.high_step)?;
        self.rec.set_time_sequence("high_step", r.high_step as i64);
        let mut doc = format!("step {}: {}\n\n", r.t, if r.success { "all constraints hold" } else { "not yet" });
        for (text, holds) in r.constraints {
            doc.push_str(&format!("{} {text}\n", if *holds { "✔" } else { "✘" }));
        }
        self.log("task/constraints", &TextDocument::new(doc))?;
        self.log("task/reward", &Scalars::new([r.reward as f64]))?;
        let holding = r.constraints.iter().filter(|c| c.1).count();
        self.log("task/holding", &Scalars::new([holding as f64]))
    }
}
