//! Observability at the edges (docs/design.md §5.11): the [`Logger`] trait and its
//! implementations, a CSV logger and a [rerun](https://rerun.io) recorder.
//!
//! What a step shows is what the paper's low-level loop is made of
//! (§4.2, Appendix D.1, Algorithm 2): the scene after the push action, the
//! push itself, the current instruction g, the reward Ψ(s_{t+1}, g) and the
//! achieved set V_t that hindsight instruction relabeling draws from; plus the
//! 64 × 64 image observation of the image setting (Appendix D.1). Training
//! code reports curves through [`Logger::log_scalar`] under namespaced metric
//! names (`charts/…`, `losses/…`).
//!
//! Loggers are plain sinks: they borrow the step's data through
//! [`StepRecord`] and never reach back into the world or the learner, so the
//! world layer does not depend on any of them (docs/design.md §1).
//!
//! * [`NullLogger`] discards everything (the default for benchmarks).
//! * [`CsvLogger`] writes one row per step and one row per scalar to two CSV
//!   files, for spreadsheets and plotting scripts.
//! * `RerunLogger` (feature `rerun`, on by default) records a 3-D rollout
//!   for the stock rerun viewer; its entity paths are documented in its module.
//!
//! The CSV and rerun loggers check the order of calls: a step must belong to
//! the episode last begun, and the global step counter must increase strictly
//! (an episode-local counter passed by mistake is reported, not recorded as a
//! silent overwrite).
//!
//! ```
//! use hal::scene::{Color, Object, Scene, Shape};
//! use hal::viz::{CsvLogger, Logger, ShapeSizes, StepRecord, TableView};
//! use nalgebra::Point3;
//!
//! let scene = Scene::new(vec![Object::large_rubber(Color::Red, Shape::Sphere, Point3::new(0.0, 0.1, 0.13))]).unwrap();
//! let mut log = CsvLogger::from_writers(Vec::new(), Vec::new());
//! log.begin_episode(0, &TableView::standard()).unwrap();
//! log.log_step(&StepRecord {
//!     episode: 0,
//!     step: 0,
//!     scene: &scene,
//!     sizes: ShapeSizes::default(),
//!     push: None,
//!     instruction: "There is a red ball; are there any blue balls left of it?",
//!     reward: 0.0,
//!     achieved: &[],
//!     image: None,
//! })
//! .unwrap();
//! log.log_scalar("charts/episode_return", 0, 0.0).unwrap();
//! let (steps, _scalars) = log.into_inner().unwrap();
//! assert!(String::from_utf8(steps).unwrap().starts_with("episode,step,instruction,reward,achieved\n"));
//! ```

#[cfg(feature = "rerun")]
pub mod crafting;
mod csv;
pub mod plot;
#[cfg(feature = "rerun")]
mod rerun;

pub use self::csv::CsvLogger;
#[cfg(feature = "rerun")]
pub use self::rerun::RerunLogger;

use crate::scene::{Color, Scene};
use nalgebra::{Point3, Vector2};
use std::path::PathBuf;

/// Everything that can go wrong while logging.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[non_exhaustive]
pub enum VizError {
    /// A log file could not be created or written.
    #[error("cannot write log file {}: {source}", path.display())]
    #[diagnostic(code(hal::viz::io))]
    Io {
        /// the file
        path: PathBuf,
        /// the cause
        #[source]
        source: std::io::Error,
    },
    /// The CSV writer failed.
    #[error("cannot write CSV log {}: {source}", path.display())]
    #[diagnostic(code(hal::viz::csv))]
    Csv {
        /// the file (or a description of the writer)
        path: PathBuf,
        /// the cause
        #[source]
        source: ::csv::Error,
    },
    /// The rerun SDK refused to create a recording or to log.
    #[cfg(feature = "rerun")]
    #[error("rerun: cannot {action}: {source}")]
    #[diagnostic(code(hal::viz::rerun))]
    Rerun {
        /// what the logger was doing
        action: String,
        /// the cause
        #[source]
        source: ::rerun::RecordingStreamError,
    },
    /// The rerun sink could not flush its data.
    #[cfg(feature = "rerun")]
    #[error("rerun: cannot flush the recording: {source}")]
    #[diagnostic(code(hal::viz::rerun_flush))]
    RerunFlush {
        /// the cause
        #[source]
        source: ::rerun::sink::SinkFlushError,
    },
    /// A metric name is not a namespaced path like `charts/episode_return`.
    #[error("bad metric name {name:?}: {reason}")]
    #[diagnostic(
        code(hal::viz::metric_name),
        help("metric names are `namespace/name` paths of letters, digits, `_`, `-` and `.`, e.g. `charts/episode_return` or `losses/td`")
    )]
    MetricName {
        /// the name given
        name: String,
        /// what is wrong with it
        reason: &'static str,
    },
    /// `log_step` was called before any `begin_episode`.
    #[error("step {step} of episode {episode} logged before any begin_episode")]
    #[diagnostic(code(hal::viz::no_episode), help("call Logger::begin_episode at every reset"))]
    NoEpisode {
        /// the step's episode
        episode: u64,
        /// the step's global step
        step: u64,
    },
    /// A step names another episode than the one last begun.
    #[error("step {step} says episode {got}, but the episode last begun is {current}")]
    #[diagnostic(code(hal::viz::episode_mismatch), help("call Logger::begin_episode at every reset"))]
    EpisodeMismatch {
        /// the episode last begun
        current: u64,
        /// the step's episode
        got: u64,
        /// the step's global step
        step: u64,
    },
    /// Episodes must be begun in increasing order.
    #[error("episode {got} begun after episode {previous}: episode numbers must increase")]
    #[diagnostic(code(hal::viz::episode_order))]
    EpisodeOrder {
        /// the episode begun before
        previous: u64,
        /// the episode now begun
        got: u64,
    },
    /// The global step counter went backwards or repeated.
    #[error(
        "step {got} logged after step {previous}: the `step` of a StepRecord is the global step and must increase"
    )]
    #[diagnostic(
        code(hal::viz::step_order),
        help("pass the run's global environment step, not the step within the episode")
    )]
    StepOrder {
        /// the step logged before
        previous: u64,
        /// the step now logged
        got: u64,
    },
    /// The table rectangle is empty or not finite.
    #[error("bad table: {axis} range ({lo}, {hi}) must be finite with lo < hi")]
    #[diagnostic(code(hal::viz::table))]
    Table {
        /// `x` or `y`
        axis: &'static str,
        /// lower bound
        lo: f64,
        /// upper bound
        hi: f64,
    },
    /// A number that must be finite is not.
    #[error("step {step}: {what} is not finite ({value})")]
    #[diagnostic(code(hal::viz::not_finite))]
    NotFinite {
        /// the step
        step: u64,
        /// which value (e.g. `reward`, `position of object 2`)
        what: String,
        /// the value
        value: f64,
    },
    /// The pushed object index is not an object of the scene.
    #[error("step {step}: push names object {index}, but the scene has {len} objects")]
    #[diagnostic(code(hal::viz::push_object))]
    PushObject {
        /// the step
        step: u64,
        /// the index given
        index: usize,
        /// number of objects in the scene
        len: usize,
    },
    /// A step, episode or size is beyond what a recording can index.
    #[error("{what} {value} is too large (at most {max})")]
    #[diagnostic(code(hal::viz::out_of_range))]
    OutOfRange {
        /// which number
        what: &'static str,
        /// its value
        value: u64,
        /// the largest value accepted
        max: u64,
    },
    /// The image buffer does not match its size, or holds values outside [0, 1].
    #[error("step {step}: bad image observation: {reason}")]
    #[diagnostic(code(hal::viz::image), help("images are height × width × 3 (HWC) f32 in [0, 1]"))]
    Image {
        /// the step
        step: u64,
        /// what is wrong
        reason: String,
    },
}

/// The table's extent in the plane (metres, table frame: left = −x, behind = −y).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableView {
    /// `(min, max)` along x
    pub x: (f64, f64),
    /// `(min, max)` along y
    pub y: (f64, f64),
}

impl TableView {
    /// The CLEVR-Robot table inside its walls: x ∈ [−0.6, 0.6], y ∈ [−0.3, 0.7] (docs/design.md §3).
    pub fn standard() -> TableView {
        TableView { x: (-0.6, 0.6), y: (-0.3, 0.7) }
    }

    /// Checks that both ranges are finite and non-empty.
    pub fn validate(&self) -> Result<(), VizError> {
        for (axis, (lo, hi)) in [("x", self.x), ("y", self.y)] {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(VizError::Table { axis, lo, hi });
            }
        }
        Ok(())
    }
}

impl Default for TableView {
    fn default() -> Self {
        TableView::standard()
    }
}

pub use crate::scene::ShapeSizes;

/// One high-level step of a task rollout (paper Algorithm 2): the
/// instruction the high level gave, and the task's constraints after the
/// T′ low-level steps it ran for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskRecord<'a> {
    /// the high-level step, counted over the whole recording
    pub high_step: u64,
    /// the step within its episode (0-based)
    pub t: u32,
    /// the instruction (HAL) or the push (flat) of this step
    pub action: &'a str,
    /// each constraint as written, and whether it holds after the step
    pub constraints: &'a [(String, bool)],
    /// the task's reward of the step
    pub reward: f32,
    /// whether every constraint holds
    pub success: bool,
}

/// The push action of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushView {
    /// where the pusher was placed before it was driven (table frame)
    pub start: Point3<f64>,
    /// the drive direction in the table plane (e.g. (1, 0) for E, (0.8, 0.8) for a diagonal)
    pub direction: Vector2<f64>,
    /// the object the action aimed at, when the action is object-centred (index into the scene)
    pub object: Option<usize>,
}

/// An image observation, borrowed: `height × width × 3` f32 values in [0, 1], row-major HWC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageView<'a> {
    /// width in pixels
    pub width: usize,
    /// height in pixels
    pub height: usize,
    /// the pixels, HWC order, each channel in [0, 1]
    pub rgb: &'a [f32],
}

impl ImageView<'_> {
    /// Checks the buffer length and the value range; `step` names the step in the error.
    pub fn validate(&self, step: u64) -> Result<(), VizError> {
        let expected = self.width.checked_mul(self.height).and_then(|n| n.checked_mul(3));
        if self.width == 0 || self.height == 0 {
            return Err(VizError::Image { step, reason: format!("size {} × {} is empty", self.width, self.height) });
        }
        for (what, v) in [("image width", self.width), ("image height", self.height)] {
            if v > u32::MAX as usize {
                return Err(VizError::OutOfRange { what, value: v as u64, max: u32::MAX as u64 });
            }
        }
        if expected != Some(self.rgb.len()) {
            return Err(VizError::Image {
                step,
                reason: format!(
                    "{} values for {} × {} × 3 (expected {})",
                    self.rgb.len(),
                    self.height,
                    self.width,
                    expected.map_or("more than usize::MAX".to_string(), |n| n.to_string())
                ),
            });
        }
        if let Some((i, v)) = self.rgb.iter().enumerate().find(|(_, v)| !(0.0..=1.0).contains(*v)) {
            let pixel = i / 3;
            return Err(VizError::Image {
                step,
                reason: format!(
                    "value {v} at row {}, column {}, channel {} is outside [0, 1]",
                    pixel / self.width,
                    pixel % self.width,
                    i % 3
                ),
            });
        }
        Ok(())
    }

    /// The pixels as 8-bit RGB (rounded), in the same HWC order.
    pub fn to_rgb8(&self) -> Vec<u8> {
        self.rgb.iter().map(|&v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).collect()
    }
}

/// One environment step, as the loggers see it.
#[derive(Debug, Clone, Copy)]
pub struct StepRecord<'a> {
    /// the episode (as given to [`Logger::begin_episode`])
    pub episode: u64,
    /// the global environment step of the run (strictly increasing over the run,
    /// across episodes; the `step` timeline)
    pub step: u64,
    /// the objects after the step: colour, shape, size, position
    pub scene: &'a Scene,
    /// how big to draw each shape
    pub sizes: ShapeSizes,
    /// the push that made this step, if any
    pub push: Option<PushView>,
    /// the instruction g the agent is following
    pub instruction: &'a str,
    /// the reward of the step (Ψ(s_{t+1}, g) in the low-level environment)
    pub reward: f64,
    /// the statements that became true in this step (the achieved set V_t)
    pub achieved: &'a [&'a str],
    /// the image observation, in the image setting
    pub image: Option<ImageView<'a>>,
}

impl StepRecord<'_> {
    /// Checks everything a logger relies on: finite reward and positions, a
    /// pushed object that exists, a finite push, a well-formed image.
    pub fn validate(&self) -> Result<(), VizError> {
        let step = self.step;
        check_time("step", step)?;
        check_time("episode", self.episode)?;
        let finite = |what: &dyn Fn() -> String, value: f64| {
            if value.is_finite() {
                Ok(())
            } else {
                Err(VizError::NotFinite { step, what: what(), value })
            }
        };
        finite(&|| "reward".to_string(), self.reward)?;
        for (i, o) in self.scene.objects.iter().enumerate() {
            for v in o.position.iter() {
                finite(&|| format!("position of object {i}"), *v)?;
            }
        }
        if let Some(p) = &self.push {
            for v in p.start.iter() {
                finite(&|| "pusher start".to_string(), *v)?;
            }
            for v in p.direction.iter() {
                finite(&|| "push direction".to_string(), *v)?;
            }
            if let Some(index) = p.object {
                if index >= self.scene.len() {
                    return Err(VizError::PushObject { step, index, len: self.scene.len() });
                }
            }
        }
        if let Some(img) = &self.image {
            img.validate(step)?;
        }
        Ok(())
    }
}

/// A sink for rollout steps and training curves (docs/design.md §5.11).
///
/// Call order: `begin_episode` at every reset, then `log_step` for each step
/// of that episode; `log_scalar` at any time; `flush` before reading the
/// output (dropping a logger also writes what it holds, but cannot report
/// errors).
pub trait Logger {
    /// A new episode starts on the given table.
    fn begin_episode(&mut self, episode: u64, table: &TableView) -> Result<(), VizError>;
    /// One environment step of the current episode.
    fn log_step(&mut self, r: &StepRecord<'_>) -> Result<(), VizError>;
    /// One point of a curve; `name` is a namespaced path such as `charts/episode_return`.
    fn log_scalar(&mut self, name: &str, step: u64, value: f64) -> Result<(), VizError>;
    /// Writes out everything buffered so far.
    fn flush(&mut self) -> Result<(), VizError>;
}

/// A logger that also records the high level of task rollouts
/// ([`TaskRecord`]): the instruction of each high-level step, then its
/// low-level steps through [`Logger::log_step`], then the constraints.
pub trait TaskLogger: Logger {
    /// A high-level step begins with `action` (the instruction given).
    fn begin_task_step(&mut self, high_step: u64, t: u32, action: &str) -> Result<(), VizError>;
    /// A high-level step ended; the constraints after it.
    fn log_task_step(&mut self, r: &TaskRecord<'_>) -> Result<(), VizError>;
}

impl TaskLogger for NullLogger {
    fn begin_task_step(&mut self, _high_step: u64, _t: u32, _action: &str) -> Result<(), VizError> {
        Ok(())
    }
    fn log_task_step(&mut self, _r: &TaskRecord<'_>) -> Result<(), VizError> {
        Ok(())
    }
}

/// A logger that discards everything and checks nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NullLogger;

impl Logger for NullLogger {
    fn begin_episode(&mut self, _episode: u64, _table: &TableView) -> Result<(), VizError> {
        Ok(())
    }
    fn log_step(&mut self, _r: &StepRecord<'_>) -> Result<(), VizError> {
        Ok(())
    }
    fn log_scalar(&mut self, _name: &str, _step: u64, _value: f64) -> Result<(), VizError> {
        Ok(())
    }
    fn flush(&mut self) -> Result<(), VizError> {
        Ok(())
    }
}

impl<L: Logger + ?Sized> Logger for Box<L> {
    fn begin_episode(&mut self, episode: u64, table: &TableView) -> Result<(), VizError> {
        (**self).begin_episode(episode, table)
    }
    fn log_step(&mut self, r: &StepRecord<'_>) -> Result<(), VizError> {
        (**self).log_step(r)
    }
    fn log_scalar(&mut self, name: &str, step: u64, value: f64) -> Result<(), VizError> {
        (**self).log_scalar(name, step, value)
    }
    fn flush(&mut self) -> Result<(), VizError> {
        (**self).flush()
    }
}

/// Fan-out: every call goes to each logger in turn (stopping at the first error).
impl<L: Logger> Logger for Vec<L> {
    fn begin_episode(&mut self, episode: u64, table: &TableView) -> Result<(), VizError> {
        self.iter_mut().try_for_each(|l| l.begin_episode(episode, table))
    }
    fn log_step(&mut self, r: &StepRecord<'_>) -> Result<(), VizError> {
        self.iter_mut().try_for_each(|l| l.log_step(r))
    }
    fn log_scalar(&mut self, name: &str, step: u64, value: f64) -> Result<(), VizError> {
        self.iter_mut().try_for_each(|l| l.log_scalar(name, step, value))
    }
    fn flush(&mut self) -> Result<(), VizError> {
        self.iter_mut().try_for_each(|l| l.flush())
    }
}

/// Checks a metric name: `namespace/name` segments of ASCII letters, digits,
/// `_`, `-` and `.`, at least two segments, none empty.
///
/// Used by [`Logger::log_scalar`] implementations together with the step check
/// of [`check_scalar_step`].
pub fn validate_metric_name(name: &str) -> Result<(), VizError> {
    let bad = |reason| Err(VizError::MetricName { name: name.to_string(), reason });
    if name.is_empty() {
        return bad("it is empty");
    }
    if !name.contains('/') {
        return bad("it has no namespace (expected e.g. `charts/…` or `losses/…`)");
    }
    if name.split('/').any(str::is_empty) {
        return bad("it has an empty path segment");
    }
    if !name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/')) {
        return bad("it has a character other than letters, digits, `_`, `-`, `.` and `/`");
    }
    Ok(())
}

/// Checks that a scalar's step fits the `step` timeline (at most `i64::MAX`).
pub fn check_scalar_step(step: u64) -> Result<(), VizError> {
    check_time("step", step)
}

/// Steps and episodes become signed 64-bit sequence times in recordings.
fn check_time(what: &'static str, value: u64) -> Result<(), VizError> {
    if value > i64::MAX as u64 {
        return Err(VizError::OutOfRange { what, value, max: i64::MAX as u64 });
    }
    Ok(())
}

/// The display colour of an object colour, as 8-bit RGB: the renderer's
/// albedo ([`crate::render::albedo`]), so the 3-D view and the image
/// observation agree.
pub fn object_rgb(color: Color) -> [u8; 3] {
    crate::render::albedo(color).map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8)
}

/// The call-order contract shared by the CSV and rerun loggers.
#[derive(Debug, Clone, Copy, Default)]
struct Sequencer {
    episode: Option<u64>,
    last_step: Option<u64>,
}

impl Sequencer {
    fn begin(&mut self, episode: u64) -> Result<(), VizError> {
        check_time("episode", episode)?;
        if let Some(previous) = self.episode {
            if episode <= previous {
                return Err(VizError::EpisodeOrder { previous, got: episode });
            }
        }
        self.episode = Some(episode);
        Ok(())
    }

    fn step(&mut self, r: &StepRecord<'_>) -> Result<(), VizError> {
        match self.episode {
            None => return Err(VizError::NoEpisode { episode: r.episode, step: r.step }),
            Some(current) if current != r.episode => {
                return Err(VizError::EpisodeMismatch { current, got: r.episode, step: r.step })
            }
            Some(_) => {}
        }
        if let Some(previous) = self.last_step {
            if r.step <= previous {
                return Err(VizError::StepOrder { previous, got: r.step });
            }
        }
        r.validate()?;
        self.last_step = Some(r.step);
        Ok(())
    }
}
