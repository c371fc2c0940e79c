//! [`CraftRecorder`]: Crafting-world rollouts as rerun recordings (feature
//! `rerun`), drawn from above, one cell per grid square.
//!
//! # Timelines
//! `step` (the global step), `episode`, and `t` (the step within its episode).
//!
//! # Entity paths
//!
//! | path | archetype | logged |
//! |---|---|---|
//! | `grid/cells` | `Image` (RGB, [`CELL_PX`] pixels a cell, row 0 at the top: y grows upwards in the world) | every step |
//! | `grid/things` | `Boxes2D`: one per occupied cell, labelled with its kind | every step |
//! | `grid/agent` | `Arrows2D`: from the agent's cell centre to the cell it faces | every step |
//! | `module` | `TextDocument`: the module being executed (`get_wood`, …) and its text | every step |
//! | `task` | `TextDocument`: the task, its sketch with the modules done so far | every step |
//! | `inventory` | `TextDocument`: what is held | every step |
//! | `reward` | `Scalars`: the task's reward | every step |
//! | `events` | `TextLog`: what the step collected, crafted or cleared, and the modules it completed | steps with any |
//!
//! The recording opens with a layout (a blueprint): the grid on the left,
//! the module, task, inventory, reward and events stacked on the right.

use super::VizError;
use crate::crafting::env::CraftStep;
use crate::crafting::{CraftState, Kind, HEIGHT, WIDTH};
use ::rerun::{
    Arrows2D, Boxes2D, Color, Image, RecordingStream, RecordingStreamBuilder, Scalars, TextDocument, TextLog,
};

/// Pixels per cell side in `grid/cells`.
pub const CELL_PX: usize = 24;

/// A kind's colour in the drawing (free cells are dark grey).
pub fn kind_rgb(k: Option<Kind>) -> [u8; 3] {
    match k {
        None => [40, 40, 40],
        Some(Kind::Boundary) => [110, 110, 110],
        Some(Kind::Workshop0) => [200, 120, 40],
        Some(Kind::Workshop1) => [170, 90, 200],
        Some(Kind::Workshop2) => [60, 160, 200],
        Some(Kind::Water) => [30, 80, 220],
        Some(Kind::Stone) => [150, 140, 130],
        Some(Kind::Iron) => [190, 190, 210],
        Some(Kind::Grass) => [70, 190, 70],
        Some(Kind::Wood) => [140, 90, 40],
        Some(Kind::Gold) => [240, 200, 30],
        Some(Kind::Gem) => [230, 60, 160],
        Some(_) => [255, 255, 255],
    }
}

/// What one recorded step shows besides the state.
#[derive(Debug, Clone, Copy)]
pub struct CraftFrame<'a> {
    /// the episode
    pub episode: u64,
    /// the global step (strictly increasing over the recording)
    pub step: u64,
    /// the step within the episode
    pub t: u32,
    /// the state after the step
    pub state: &'a CraftState,
    /// what the step did (`None` for the first frame of an episode)
    pub outcome: Option<&'a CraftStep>,
    /// the module being executed, and its text (`None`: a policy without modules)
    pub module: Option<(&'a str, &'a str)>,
    /// the task's name and sketch, with how many of its modules are done
    pub task: Option<(&'a str, &'a [crate::crafting::Module], usize)>,
}

/// Records Crafting rollouts (see the module docs).
pub struct CraftRecorder {
    rec: RecordingStream,
    last: Option<u64>,
}

impl std::fmt::Debug for CraftRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CraftRecorder").field("last", &self.last).finish_non_exhaustive()
    }
}

fn cell_centre(x: usize, y: usize) -> [f32; 2] {
    let px = CELL_PX as f32;
    [(x as f32 + 0.5) * px, ((HEIGHT - 1 - y) as f32 + 0.5) * px]
}

impl CraftRecorder {
    /// Records into an `.rrd` file (created or truncated now).
    pub fn save(path: impl AsRef<std::path::Path>) -> Result<CraftRecorder, VizError> {
        let path = path.as_ref();
        let rec = RecordingStreamBuilder::new(super::rerun::APPLICATION_ID)
            .enabled(true)
            .recording_name(path.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default())
            .save(path)
            .map_err(|source| VizError::Rerun { action: format!("create recording {}", path.display()), source })?;
        CraftRecorder::from_stream(rec)
    }

    /// Wraps a recording stream (any sink the SDK offers) and sends the layout.
    pub fn from_stream(rec: RecordingStream) -> Result<CraftRecorder, VizError> {
        use ::rerun::blueprint::{
            Blueprint, BlueprintActivation, Horizontal, Spatial2DView, TextDocumentView, TextLogView, TimeSeriesView,
            Vertical,
        };
        let side = Vertical::new([
            TextDocumentView::new("module").with_origin("module").into(),
            TextDocumentView::new("task").with_origin("task").into(),
            TextDocumentView::new("inventory").with_origin("inventory").into(),
            TimeSeriesView::new("reward").with_origin("reward").into(),
            TextLogView::new("events").with_origin("events").into(),
        ]);
        let root = Horizontal::new([Spatial2DView::new("grid").with_origin("grid").into(), side.into()])
            .with_column_shares([3.0, 2.0]);
        Blueprint::new(root)
            .send(&rec, BlueprintActivation { make_active: true, make_default: true })
            .map_err(|source| VizError::Rerun { action: "send the crafting layout".into(), source })?;
        Ok(CraftRecorder { rec, last: None })
    }

    fn log(&self, path: &str, what: &impl ::rerun::AsComponents) -> Result<(), VizError> {
        self.rec.log(path, what).map_err(|source| VizError::Rerun { action: format!("log {path}"), source })
    }

    /// Logs one frame (see the module docs).
    pub fn log_frame(&mut self, f: &CraftFrame<'_>) -> Result<(), VizError> {
        super::check_scalar_step(f.step)?;
        if let Some(previous) = self.last.filter(|&l| f.step <= l) {
            return Err(VizError::StepOrder { previous, got: f.step });
        }
        self.last = Some(f.step);
        self.rec.set_time_sequence("step", f.step as i64);
        self.rec.set_time_sequence("episode", f.episode as i64);
        self.rec.set_time_sequence("t", i64::from(f.t));
        let s = f.state;
        // the cells, as an image
        let (w, h) = (WIDTH * CELL_PX, HEIGHT * CELL_PX);
        let mut rgb = vec![0u8; w * h * 3];
        for y in 0..HEIGHT {
            for x in 0..WIDTH {
                let c = kind_rgb(s.at(x, y));
                let row0 = (HEIGHT - 1 - y) * CELL_PX;
                for py in row0 + 1..row0 + CELL_PX - 1 {
                    for px in x * CELL_PX + 1..(x + 1) * CELL_PX - 1 {
                        rgb[(py * w + px) * 3..(py * w + px) * 3 + 3].copy_from_slice(&c);
                    }
                }
            }
        }
        self.log("grid/cells", &Image::from_rgb24(rgb, [w as u32, h as u32]))?;
        let things: Vec<_> = s.things().filter(|(_, k)| *k != Kind::Boundary).collect();
        let half = CELL_PX as f32 * 0.45;
        let boxes = Boxes2D::from_centers_and_half_sizes(
            things.iter().map(|((x, y), _)| cell_centre(*x, *y)),
            things.iter().map(|_| [half, half]),
        )
        .with_colors(things.iter().map(|(_, k)| {
            let c = kind_rgb(Some(*k));
            Color::from_rgb(c[0], c[1], c[2])
        }))
        .with_labels(things.iter().map(|(_, k)| k.name()));
        self.log("grid/things", &boxes)?;
        let (ax, ay) = s.pos();
        let (fx, fy) = s.faced();
        let [cx, cy] = cell_centre(ax, ay);
        let [tx, ty] = cell_centre(fx, fy);
        let arrow = Arrows2D::from_vectors([[(tx - cx) * 0.8, (ty - cy) * 0.8]])
            .with_origins([[cx, cy]])
            .with_colors([Color::from_rgb(255, 255, 255)])
            .with_labels([format!("agent, facing {}", s.facing().name())]);
        self.log("grid/agent", &arrow)?;
        let module = match f.module {
            Some((name, text)) => format!("{name}\n\n\"{text}\""),
            None => "(no module: the policy acts on primitive actions)".into(),
        };
        self.log("module", &TextDocument::new(module))?;
        if let Some((name, sketch, done)) = f.task {
            let mut doc = format!("task: {name} (have a {name})\n\nsketch:\n");
            for (i, m) in sketch.iter().enumerate() {
                doc.push_str(&format!(
                    "{} {m}\n",
                    if i < done {
                        "✔"
                    } else if i == done {
                        "▶"
                    } else {
                        "·"
                    }
                ));
            }
            self.log("task", &TextDocument::new(doc))?;
        }
        let held: Vec<String> =
            Kind::ALL.iter().filter(|k| s.held(**k) > 0).map(|k| format!("{k} × {}", s.held(*k))).collect();
        self.log("inventory", &TextDocument::new(if held.is_empty() { "nothing".into() } else { held.join("\n") }))?;
        if let Some(step) = f.outcome {
            self.log("reward", &Scalars::new([f64::from(step.reward)]))?;
            let o = &step.outcome;
            let mut events = vec![];
            if let Some(k) = o.collected {
                events.push(format!("collected {k}"));
            }
            if !o.crafted.is_empty() {
                let names: Vec<&str> = o.crafted.iter().map(|k| k.name()).collect();
                events.push(format!("crafted {} at workshop {}", names.join(", "), o.workshop.unwrap_or(0)));
            }
            if let Some(k) = o.cleared {
                events.push(format!("cleared {k}"));
            }
            if !step.modules.is_empty() {
                let names: Vec<String> = step.modules.iter().map(|m| m.name()).collect();
                events.push(format!("completed {}", names.join(", ")));
            }
            if step.terminated {
                events.push("task done".into());
            }
            if !events.is_empty() {
                self.log("events", &TextLog::new(format!("t {}: {}", f.t, events.join("; "))))?;
            }
        }
        Ok(())
    }

    /// Waits until everything is written.
    pub fn flush(&mut self) -> Result<(), VizError> {
        self.rec.flush_blocking().map_err(|source| VizError::RerunFlush { source })
    }
}
