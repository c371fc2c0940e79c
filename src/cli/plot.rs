//! `hal plot`: goals per episode of several runs on one chart (the paper's
//! Fig. 4 form), from their `metrics.csv`, as PNG or SVG.

use clap::{Args, ValueEnum};
use hal::viz::plot::{read_metrics, smooth, smooth_weighted, Chart, Metrics, Series};
use miette::{miette, IntoDiagnostic, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Which goals-per-episode figure of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Column {
    /// the ε-greedy training episodes of each cycle
    Train,
    /// the evaluation episodes (cycles with `schedule.eval_episodes`)
    Eval,
}

/// Which figure of a run (goals for `hal train low` runs; success rate and
/// return for `hal train high|flat` runs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Metric {
    /// goals per episode (low level)
    Goals,
    /// success rate in % (task runs)
    Success,
    /// return per episode (task runs)
    Return,
}

/// The x axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum XAxis {
    /// environment steps
    EnvSteps,
    /// agent steps of a task run (high-level steps for HAL, pushes for flat):
    /// the axis that counts a step in which a generated sentence named no
    /// instruction, and the low level did nothing
    AgentSteps,
    /// gradient updates
    Updates,
    /// training wall-clock seconds
    Wall,
}

/// Arguments of `hal plot`.
#[derive(Args, Debug)]
pub struct PlotArgs {
    /// run directories (or their metrics.csv files)
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// the chart to write: .png or .svg
    #[arg(short, long)]
    pub out: PathBuf,
    /// legend labels, one per run, comma-separated (default: the run directory names)
    #[arg(long, value_delimiter = ',')]
    pub labels: Vec<String>,
    /// which figure to plot
    #[arg(long, value_enum, default_value = "train")]
    pub column: Column,
    /// goals (low-level runs), or success / return (task runs; x = low-level steps)
    #[arg(long, value_enum, default_value = "goals")]
    pub metric: Metric,
    /// the x axis
    #[arg(long, value_enum, default_value = "env-steps")]
    pub x: XAxis,
    /// centred moving average over this many points (1: none)
    #[arg(long, default_value_t = 1)]
    pub smooth: usize,
    /// plot only points with x at most this (e.g. the first 60,000 steps of a longer run)
    #[arg(long)]
    pub xmax: Option<f64>,
    /// a horizontal reference line, LABEL=Y (repeatable), e.g. "random=1.21"
    #[arg(long, value_name = "LABEL=Y")]
    pub hline: Vec<String>,
    /// merge the runs that share a label into one curve: their mean, with a
    /// band of ± their standard deviation (seeds of one agent, as Fig. 5 draws them)
    #[arg(long)]
    pub mean: bool,
    /// chart title (default: the metric's name)
    #[arg(long)]
    pub title: Option<String>,
    /// width in pixels
    #[arg(long, default_value_t = 800)]
    pub width: u32,
    /// height in pixels
    #[arg(long, default_value_t = 480)]
    pub height: u32,
}

fn metrics_path(run: &Path) -> PathBuf {
    if run.is_dir() {
        run.join("metrics.csv")
    } else {
        run.to_path_buf()
    }
}

fn label_of(run: &Path) -> String {
    let p = if run.is_dir() { run } else { run.parent().unwrap_or(run) };
    p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| p.display().to_string())
}

fn series_of(m: &Metrics, args: &PlotArgs, path: &Path) -> Result<Vec<(f64, f64)>> {
    let x = match args.x {
        XAxis::EnvSteps => &m.env_steps,
        XAxis::AgentSteps => return Err(miette!("{}: --x agent-steps is for task runs", path.display())),
        XAxis::Updates => &m.updates,
        XAxis::Wall => &m.wall_s,
    };
    if x.len() != m.env_steps.len() {
        return Err(miette!("{}: no column for the x axis {:?}", path.display(), args.x));
    }
    let y = match args.column {
        Column::Train => smooth(&m.goals_per_episode, args.smooth),
        Column::Eval => {
            if m.eval_goals_per_episode.iter().all(|v| !v.is_finite()) {
                return Err(miette!(
                    "{}: no evaluation figures (the run had schedule.eval_episodes = 0); use --column train",
                    path.display()
                ));
            }
            // evaluations are sparse: smooth over the evaluated cycles only
            let (xs, ys): (Vec<f64>, Vec<f64>) =
                x.iter().zip(&m.eval_goals_per_episode).filter(|p| p.1.is_finite()).map(|(a, b)| (*a, *b)).unzip();
            return Ok(xs.into_iter().zip(smooth(&ys, args.smooth)).collect());
        }
    };
    Ok(x.iter().copied().zip(y).collect())
}

/// The points of a task run (`hal train high|flat`): success rate (%) or
/// return against low-level steps, updates or wall-clock.
fn task_series(path: &Path, args: &PlotArgs) -> Result<Vec<(f64, f64)>> {
    let x = match args.x {
        XAxis::EnvSteps => "charts/low_steps",
        XAxis::AgentSteps => "charts/steps",
        XAxis::Updates => "charts/updates",
        XAxis::Wall => "perf/wall_s",
    };
    let (y, scale) = match (args.metric, args.column) {
        (Metric::Success, Column::Train) => ("charts/success_rate", 100.0),
        (Metric::Success, Column::Eval) => ("charts/eval_success_rate", 100.0),
        (_, Column::Train) => ("charts/return", 1.0),
        (_, Column::Eval) => ("charts/eval_return", 1.0),
    };
    // training rows are weighted by their episodes (the cumulative `charts/episodes` of
    // `hal train`'s files; a file without it weighs every row alike): a run's last row,
    // cut short by the step budget, may hold a single episode
    let read = |names: &[&str]| hal::viz::plot::read_columns(path, names).map_err(|e| miette!("{e}"));
    let cols = match args.column {
        Column::Train => read(&[x, y, "charts/episodes"]).or_else(|_| read(&[x, y]))?,
        Column::Eval => read(&[x, y])?,
    };
    let episodes = |i: usize| match cols.get(2) {
        Some(e) => (e[i] - if i == 0 { 0.0 } else { e[i - 1] }).max(0.0),
        None => 1.0,
    };
    let kept: Vec<usize> = (0..cols[0].len()).filter(|&i| cols[1][i].is_finite()).collect();
    let xs: Vec<f64> = kept.iter().map(|&i| cols[0][i]).collect();
    let ys: Vec<f64> = kept.iter().map(|&i| cols[1][i] * scale).collect();
    let ws: Vec<f64> = kept.iter().map(|&i| episodes(i)).collect();
    Ok(xs.into_iter().zip(smooth_weighted(&ys, &ws, args.smooth)).collect())
}

/// Runs `hal plot`.
pub fn run(args: &PlotArgs, out: &mut impl Write) -> Result<()> {
    if !args.labels.is_empty() && args.labels.len() != args.runs.len() {
        return Err(miette!("--labels has {} names for {} runs", args.labels.len(), args.runs.len()));
    }
    if args.mean && args.column == Column::Eval {
        return Err(miette!("--mean draws training curves; the evaluations are too sparse (use --column train)"));
    }
    let mut series = Vec::new();
    // --mean: (label, curves) in the order the labels first appear
    type Curve = Vec<(f64, f64)>;
    let mut groups: Vec<(String, Vec<Curve>)> = Vec::new();
    for (i, run) in args.runs.iter().enumerate() {
        let path = metrics_path(run);
        let mut pts = if args.metric == Metric::Goals {
            let m = read_metrics(&path).map_err(|e| miette!("{e}"))?;
            series_of(&m, args, &path)?
        } else {
            task_series(&path, args)?
        };
        if let Some(xmax) = args.xmax {
            pts.retain(|p| p.0 <= xmax);
        }
        let label = args.labels.get(i).cloned().unwrap_or_else(|| label_of(run));
        if args.mean {
            match groups.iter_mut().find(|g| g.0 == label) {
                Some(g) => g.1.push(pts),
                None => groups.push((label, vec![pts])),
            }
        } else {
            series.push(if args.column == Column::Eval { Series::dots(label, pts) } else { Series::line(label, pts) });
        }
    }
    for (label, runs) in groups {
        let n = runs.len();
        let s = Series::mean(format!("{label} (mean ± std, {n} run{})", if n == 1 { "" } else { "s" }), &runs, 100);
        if s.points.is_empty() {
            return Err(miette!("--mean: the runs labelled {label:?} share no range of the x axis"));
        }
        series.push(s);
    }
    let xmax = series.iter().flat_map(|s: &Series| &s.points).map(|p| p.0).fold(0.0, f64::max);
    for (i, h) in args.hline.iter().enumerate() {
        let (label, y) =
            h.rsplit_once('=').ok_or_else(|| miette!("--hline {h:?}: expected LABEL=Y, e.g. random=1.21"))?;
        let y: f64 = y.trim().parse().map_err(|_| miette!("--hline {h:?}: {y:?} is not a number"))?;
        let mut s = Series::line(label, vec![(0.0, y), (xmax, y)]);
        s.color = Some([[90, 90, 90], [0, 0, 0], [160, 160, 160]][i % 3]);
        series.push(s);
    }
    let x_label = match args.x {
        XAxis::EnvSteps if args.metric != Metric::Goals => "low-level environment steps",
        XAxis::EnvSteps => "environment steps",
        XAxis::AgentSteps => "agent steps (high-level steps)",
        XAxis::Updates => "gradient updates",
        XAxis::Wall => "training wall-clock [s]",
    };
    let y_label = match (args.metric, args.column) {
        (Metric::Goals, Column::Train) => "goals per episode (training, ε-greedy)",
        (Metric::Goals, Column::Eval) => "goals per episode (evaluation)",
        (Metric::Success, Column::Train) => "success rate, % (training, ε-greedy)",
        (Metric::Success, Column::Eval) => "success rate, % (evaluation)",
        (Metric::Return, Column::Train) => "return per episode (training, ε-greedy)",
        (Metric::Return, Column::Eval) => "return per episode (evaluation)",
    };
    let title = args.title.clone().unwrap_or_else(|| {
        match args.metric {
            Metric::Goals => "goals per episode",
            Metric::Success => "success rate",
            Metric::Return => "return per episode",
        }
        .to_string()
    });
    let chart = Chart { title, x_label: x_label.into(), y_label: y_label.into(), series };
    chart.write(&args.out, args.width, args.height).map_err(|e| miette!("{e}"))?;
    let n = args.runs.len();
    writeln!(out, "wrote {} ({n} run{})", args.out.display(), if n == 1 { "" } else { "s" }).into_diagnostic()
}
