//! Line charts of training metrics, as PNG and SVG (`hal plot`, and the
//! `learning_curve.{png,svg}` of every run directory).
//!
//! One [`Chart`] layout is drawn twice: into an SVG string (crisp, editable)
//! and into an RGB raster encoded as PNG (what a README or an issue shows
//! inline). The raster is drawn with `embedded-graphics`, whose built-in
//! bitmap fonts (ISO 8859-7, so "ε" prints) need no font files on the
//! machine; the PNG is encoded by the `png` crate the renderer already uses.
//!
//! [`read_metrics`] reads a run's `metrics.csv` by column *name*, so the
//! charts keep working when columns are added.
//!
//! ```
//! use hal::viz::plot::{Chart, Series};
//! let chart = Chart {
//!     title: "toy".into(),
//!     x_label: "environment steps".into(),
//!     y_label: "goals per episode".into(),
//!     series: vec![Series::line("language", vec![(0.0, 1.0), (1000.0, 4.0)])],
//! };
//! let png = chart.png(640, 400).unwrap();
//! assert_eq!(&png[1..4], b"PNG");
//! assert!(chart.svg(640, 400).contains("language"));
//! ```

use embedded_graphics::mono_font::iso_8859_7::{FONT_6X10, FONT_7X13, FONT_7X13_BOLD};
use embedded_graphics::mono_font::{MonoFont, MonoTextStyle};
use embedded_graphics::pixelcolor::Rgb888;
use embedded_graphics::prelude::*;
use embedded_graphics::primitives::{Circle, Line, PrimitiveStyle, Rectangle, Triangle};
use embedded_graphics::text::{Alignment, Baseline, Text, TextStyleBuilder};
use std::path::Path;

/// The colours series take in order (matplotlib's "tab10").
pub const PALETTE: [[u8; 3]; 10] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [255, 127, 14],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// a polyline
    Line,
    /// a polyline with a dot at every point
    LineDots,
}

/// One named curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// legend text
    pub label: String,
    /// (x, y) points in drawing order; non-finite points are skipped
    pub points: Vec<(f64, f64)>,
    /// colour; `None` takes the next one of [`PALETTE`]
    pub color: Option<[u8; 3]>,
    /// line or line with dots
    pub style: Style,
    /// a shaded band of ± this around each point (empty: none), e.g. a
    /// standard deviation over seeds; one value per point
    pub spread: Vec<f64>,
    /// the band is clipped to [low, high] (`None`: not clipped)
    pub bounds: Option<(f64, f64)>,
}

impl Series {
    /// A plain line in the next palette colour.
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series { label: label.into(), points, color: None, style: Style::Line, spread: Vec::new(), bounds: None }
    }

    /// The mean of several curves with a band of ± their standard deviation
    /// ([`mean_and_std`] on `grid` points), clipped to the range of the
    /// curves' values: a band of success rates that all lie in [0, 1] stays
    /// within 100 %.
    pub fn mean(label: impl Into<String>, runs: &[Vec<(f64, f64)>], grid: usize) -> Series {
        let m = mean_and_std(runs, grid);
        let ys = || runs.iter().flatten().map(|p| p.1).filter(|y| y.is_finite());
        let bounds = (ys().fold(f64::INFINITY, f64::min), ys().fold(f64::NEG_INFINITY, f64::max));
        Series {
            label: label.into(),
            points: m.iter().map(|&(x, y, _)| (x, y)).collect(),
            color: None,
            style: Style::Line,
            spread: m.iter().map(|p| p.2).collect(),
            bounds: (bounds.0 <= bounds.1).then_some(bounds),
        }
    }

    /// The band's (x, low, high) points, where there is one.
    fn band(&self) -> Vec<(f64, f64, f64)> {
        self.points
            .iter()
            .zip(&self.spread)
            .filter(|(p, d)| p.0.is_finite() && p.1.is_finite() && d.is_finite())
            .map(|(&(x, y), &d)| {
                let (lo, hi) = self.bounds.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
                (x, (y - d).max(lo), (y + d).min(hi))
            })
            .collect()
    }

    /// A line with a dot at each point.
    pub fn dots(label: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series { label: label.into(), points, color: None, style: Style::LineDots, spread: Vec::new(), bounds: None }
    }
}

/// Curves sampled at different x (runs whose rows fall at different steps)
/// brought onto one grid of `points` evenly spaced x over the range every
/// curve covers, by linear interpolation: `(x, mean, standard deviation)`,
/// the deviation over the curves (population, n in the denominator). Each
/// curve's x must be non-decreasing; curves with fewer than two finite
/// points are left out. Empty when no range is shared.
pub fn mean_and_std(runs: &[Vec<(f64, f64)>], points: usize) -> Vec<(f64, f64, f64)> {
    let runs: Vec<Vec<(f64, f64)>> = runs
        .iter()
        .map(|r| r.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite()).collect::<Vec<_>>())
        .filter(|r| r.len() >= 2)
        .collect();
    if runs.is_empty() || points == 0 {
        return Vec::new();
    }
    let lo = runs.iter().map(|r| r[0].0).fold(f64::NEG_INFINITY, f64::max);
    let hi = runs.iter().map(|r| r[r.len() - 1].0).fold(f64::INFINITY, f64::min);
    if hi < lo {
        return Vec::new();
    }
    let at = |r: &[(f64, f64)], x: f64| {
        let i = r.partition_point(|p| p.0 < x).clamp(1, r.len() - 1);
        let ((x0, y0), (x1, y1)) = (r[i - 1], r[i]);
        if x1 > x0 {
            y0 + (y1 - y0) * (x - x0) / (x1 - x0)
        } else {
            y1
        }
    };
    (0..points)
        .map(|k| {
            let x = if points == 1 { lo } else { lo + (hi - lo) * k as f64 / (points - 1) as f64 };
            let ys: Vec<f64> = runs.iter().map(|r| at(r, x)).collect();
            let n = ys.len() as f64;
            let mean = ys.iter().sum::<f64>() / n;
            let var = ys.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / n;
            (x, mean, var.sqrt())
        })
        .collect()
}

/// A line chart: axes from zero to a rounded maximum, ticks, legend.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// title above the plot
    pub title: String,
    /// x axis label
    pub x_label: String,
    /// y axis label (printed above the y axis)
    pub y_label: String,
    /// the curves
    pub series: Vec<Series>,
}

/// A chart that cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// the file cannot be written
    #[error("{path}: {error}")]
    Io {
        /// the file
        path: String,
        /// what went wrong
        error: std::io::Error,
    },
    /// PNG encoding failed
    #[error("{path}: PNG encoding: {error}")]
    Png {
        /// the file
        path: String,
        /// what went wrong
        error: png::EncodingError,
    },
    /// the output's extension is neither .png nor .svg
    #[error("{0}: the output must end in .png or .svg")]
    Extension(String),
    /// a metrics file is malformed
    #[error("{path}:{line}: {message}")]
    Metrics {
        /// the file
        path: String,
        /// 1-based line
        line: usize,
        /// what is wrong
        message: String,
    },
}

/// Ticks from 0 to at least `max`: a step of 1, 2 or 5 × 10ᵏ giving 4–8 ticks.
pub fn ticks(max: f64) -> Vec<f64> {
    ticks_between(0.0, max)
}

/// Round ticks from at most `min.min(0)` to at least `max.max(0)`: an axis
/// that always shows zero, below it for negative figures (returns).
pub fn ticks_between(min: f64, max: f64) -> Vec<f64> {
    let lo = if min.is_finite() { min.min(0.0) } else { 0.0 };
    let hi = if max.is_finite() { max.max(0.0) } else { 0.0 };
    let (lo, hi) = if hi - lo > 0.0 { (lo, hi) } else { (0.0, 1.0) };
    let span = hi - lo;
    let mag = 10f64.powf((span / 5.0).log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| span / s <= 7.0).unwrap_or(10.0 * mag);
    let first = (lo / step + 1e-9).floor() as i64;
    let last = (hi / step - 1e-9).ceil() as i64;
    (first..=last).map(|i| i as f64 * step).collect()
}

/// A tick label: integers plainly, thousands as `k`, millions as `M`, else one or two decimals.
pub fn tick_label(v: f64) -> String {
    let a = v.abs();
    if a >= 1e6 && (v / 1e6).fract().abs() < 1e-9 {
        format!("{}M", v / 1e6)
    } else if a >= 1e6 {
        format!("{:.1}M", v / 1e6)
    } else if a >= 1e3 && (v / 1e3).fract().abs() < 1e-9 {
        format!("{}k", v / 1e3)
    } else if v.fract().abs() < 1e-9 {
        format!("{v:.0}")
    } else if (v * 10.0).fract().abs() < 1e-9 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// Pixel geometry shared by both outputs.
struct Frame {
    left: f64,
    right: f64,
    top: f64,
    bottom: f64,
    xt: Vec<f64>,
    yt: Vec<f64>,
}

impl Frame {
    fn new(chart: &Chart, w: u32, h: u32) -> Frame {
        let finite = || chart.series.iter().flat_map(|s| &s.points).filter(|p| p.0.is_finite() && p.1.is_finite());
        let xmax = finite().map(|p| p.0).fold(0.0, f64::max);
        let ymax = finite().map(|p| p.1).fold(0.0, f64::max);
        let ymax = chart.series.iter().flat_map(Series::band).map(|b| b.2).fold(ymax, f64::max);
        let ymin = finite().map(|p| p.1).fold(0.0, f64::min);
        let ymin = chart.series.iter().flat_map(Series::band).map(|b| b.1).fold(ymin, f64::min);
        Frame {
            left: 60.0,
            right: w as f64 - 20.0,
            top: 50.0,
            bottom: h as f64 - 45.0,
            xt: ticks(xmax),
            yt: ticks_between(ymin, ymax),
        }
    }
    fn x(&self, v: f64) -> f64 {
        self.left + v / self.xt.last().copied().unwrap_or(1.0) * (self.right - self.left)
    }
    fn y(&self, v: f64) -> f64 {
        let (lo, hi) = (self.yt.first().copied().unwrap_or(0.0), self.yt.last().copied().unwrap_or(1.0));
        self.bottom - (v - lo) / (hi - lo) * (self.bottom - self.top)
    }
}

fn colors(chart: &Chart) -> Vec<[u8; 3]> {
    let mut next = 0;
    chart
        .series
        .iter()
        .map(|s| {
            s.color.unwrap_or_else(|| {
                next += 1;
                PALETTE[(next - 1) % PALETTE.len()]
            })
        })
        .collect()
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// An RGB raster embedded-graphics draws into.
struct Canvas {
    w: u32,
    h: u32,
    rgb: Vec<u8>,
}

impl OriginDimensions for Canvas {
    fn size(&self) -> Size {
        Size::new(self.w, self.h)
    }
}

impl DrawTarget for Canvas {
    type Color = Rgb888;
    type Error = std::convert::Infallible;
    fn draw_iter<I: IntoIterator<Item = Pixel<Rgb888>>>(&mut self, pixels: I) -> Result<(), Self::Error> {
        for Pixel(p, c) in pixels {
            if p.x >= 0 && p.y >= 0 && (p.x as u32) < self.w && (p.y as u32) < self.h {
                let i = 3 * (p.y as usize * self.w as usize + p.x as usize);
                self.rgb[i..i + 3].copy_from_slice(&[c.r(), c.g(), c.b()]);
            }
        }
        Ok(())
    }
}

impl Chart {
    /// The chart as an SVG document of `w` × `h` pixels.
    pub fn svg(&self, w: u32, h: u32) -> String {
        let f = Frame::new(self, w, h);
        let cols = colors(self);
        let mut o = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n\
             <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
             <text x=\"{}\" y=\"22\" font-size=\"15\" font-weight=\"bold\">{}</text>\n\
             <text x=\"{}\" y=\"{}\">{}</text>\n\
             <text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n",
            f.left,
            xml_escape(&self.title),
            f.left - 40.0,
            f.top - 10.0,
            xml_escape(&self.y_label),
            (f.left + f.right) / 2.0,
            f.bottom + 36.0,
            xml_escape(&self.x_label),
        );
        for &t in &f.xt {
            let x = f.x(t);
            o += &format!(
                "<line x1=\"{x:.1}\" y1=\"{:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#e0e0e0\"/><text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>\n",
                f.top,
                f.bottom,
                f.bottom + 16.0,
                tick_label(t)
            );
        }
        for &t in &f.yt {
            let y = f.y(t);
            o += &format!(
                "<line x1=\"{:.1}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#e0e0e0\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>\n",
                f.left,
                f.right,
                f.left - 6.0,
                y + 4.0,
                tick_label(t)
            );
        }
        o += &format!(
            "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"none\" stroke=\"black\"/>\n",
            f.left,
            f.top,
            f.right - f.left,
            f.bottom - f.top
        );
        for (s, c) in self.series.iter().zip(&cols) {
            let band = s.band();
            if band.len() >= 2 {
                let color = format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2]);
                let upper = band.iter().map(|&(x, _, hi)| (f.x(x), f.y(hi)));
                let lower = band.iter().rev().map(|&(x, lo, _)| (f.x(x), f.y(lo)));
                let list = upper.chain(lower).map(|(x, y)| format!("{x:.1},{y:.1}")).collect::<Vec<_>>().join(" ");
                o += &format!("<polygon fill=\"{color}\" fill-opacity=\"0.2\" stroke=\"none\" points=\"{list}\"/>\n");
            }
        }
        for (i, (s, c)) in self.series.iter().zip(&cols).enumerate() {
            let color = format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2]);
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .map(|&(x, y)| (f.x(x), f.y(y)))
                .collect();
            let list = pts.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect::<Vec<_>>().join(" ");
            o += &format!("<polyline fill=\"none\" stroke=\"{color}\" stroke-width=\"1.8\" points=\"{list}\"/>\n");
            if s.style == Style::LineDots {
                for (x, y) in &pts {
                    o += &format!("<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"2.5\" fill=\"{color}\"/>\n");
                }
            }
            let ly = f.top + 16.0 + 16.0 * i as f64;
            o += &format!(
                "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{color}\" stroke-width=\"3\"/><text x=\"{:.1}\" y=\"{ly:.1}\">{}</text>\n",
                f.left + 10.0,
                ly - 4.0,
                f.left + 30.0,
                ly - 4.0,
                f.left + 36.0,
                xml_escape(&s.label)
            );
        }
        o + "</svg>\n"
    }

    /// The chart as PNG bytes of `w` × `h` pixels.
    pub fn png(&self, w: u32, h: u32) -> Result<Vec<u8>, png::EncodingError> {
        let mut cv = Canvas { w, h, rgb: vec![255; 3 * w as usize * h as usize] };
        self.draw(&mut cv);
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.write_header()?.write_image_data(&cv.rgb)?;
        Ok(out)
    }

    fn draw(&self, cv: &mut Canvas) {
        let (w, h) = (cv.w, cv.h);
        let f = Frame::new(self, w, h);
        let black = Rgb888::BLACK;
        let grid = PrimitiveStyle::with_stroke(Rgb888::new(224, 224, 224), 1);
        let text = |cv: &mut Canvas, s: &str, x: f64, y: f64, font: &MonoFont<'_>, align: Alignment, c: Rgb888| {
            let style = TextStyleBuilder::new().alignment(align).baseline(Baseline::Middle).build();
            let _ =
                Text::with_text_style(s, Point::new(x as i32, y as i32), MonoTextStyle::new(font, c), style).draw(cv);
        };
        let p = |x: f64, y: f64| Point::new(x.round() as i32, y.round() as i32);
        for &t in &f.xt {
            let x = f.x(t);
            let _ = Line::new(p(x, f.top), p(x, f.bottom)).into_styled(grid).draw(cv);
            text(cv, &tick_label(t), x, f.bottom + 12.0, &FONT_6X10, Alignment::Center, black);
        }
        for &t in &f.yt {
            let y = f.y(t);
            let _ = Line::new(p(f.left, y), p(f.right, y)).into_styled(grid).draw(cv);
            text(cv, &tick_label(t), f.left - 6.0, y, &FONT_6X10, Alignment::Right, black);
        }
        let _ = Rectangle::with_corners(p(f.left, f.top), p(f.right, f.bottom))
            .into_styled(PrimitiveStyle::with_stroke(black, 1))
            .draw(cv);
        text(cv, &self.title, f.left, 18.0, &FONT_7X13_BOLD, Alignment::Left, black);
        text(cv, &self.y_label, f.left - 40.0, f.top - 12.0, &FONT_7X13, Alignment::Left, black);
        text(cv, &self.x_label, (f.left + f.right) / 2.0, f.bottom + 32.0, &FONT_7X13, Alignment::Center, black);
        let cols = colors(self);
        for (s, c) in self.series.iter().zip(&cols) {
            // the band: a fifth of the colour over white, as quads of two triangles
            let tint = |v: u8| (255.0 - (255.0 - f64::from(v)) * 0.2).round() as u8;
            let fill = PrimitiveStyle::with_fill(Rgb888::new(tint(c[0]), tint(c[1]), tint(c[2])));
            for w in s.band().windows(2) {
                let (a, b) = (w[0], w[1]);
                let (a_lo, a_hi, b_lo, b_hi) =
                    (p(f.x(a.0), f.y(a.1)), p(f.x(a.0), f.y(a.2)), p(f.x(b.0), f.y(b.1)), p(f.x(b.0), f.y(b.2)));
                let _ = Triangle::new(a_lo, a_hi, b_hi).into_styled(fill).draw(cv);
                let _ = Triangle::new(a_lo, b_hi, b_lo).into_styled(fill).draw(cv);
            }
        }
        for (i, (s, c)) in self.series.iter().zip(cols).enumerate() {
            let color = Rgb888::new(c[0], c[1], c[2]);
            let pts: Vec<Point> = s
                .points
                .iter()
                .filter(|q| q.0.is_finite() && q.1.is_finite())
                .map(|&(x, y)| p(f.x(x), f.y(y)))
                .collect();
            let stroke = PrimitiveStyle::with_stroke(color, 2);
            for pair in pts.windows(2) {
                let _ = Line::new(pair[0], pair[1]).into_styled(stroke).draw(cv);
            }
            if s.style == Style::LineDots || pts.len() == 1 {
                for &q in &pts {
                    let _ = Circle::with_center(q, 6).into_styled(PrimitiveStyle::with_fill(color)).draw(cv);
                }
            }
            let ly = f.top + 12.0 + 16.0 * i as f64;
            let _ = Line::new(p(f.left + 10.0, ly), p(f.left + 30.0, ly))
                .into_styled(PrimitiveStyle::with_stroke(color, 3))
                .draw(cv);
            text(cv, &s.label, f.left + 36.0, ly, &FONT_7X13, Alignment::Left, black);
        }
    }

    /// Writes the chart to `path` as PNG or SVG by its extension, atomically
    /// (a temporary sibling renamed into place).
    pub fn write(&self, path: &Path, w: u32, h: u32) -> Result<(), PlotError> {
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        let bytes = match ext.as_deref() {
            Some("png") => {
                self.png(w, h).map_err(|error| PlotError::Png { path: path.display().to_string(), error })?
            }
            Some("svg") => self.svg(w, h).into_bytes(),
            _ => return Err(PlotError::Extension(path.display().to_string())),
        };
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let tmp = path.with_file_name(format!(".{name}.tmp"));
        let io = |p: &Path| {
            let p = p.display().to_string();
            move |error| PlotError::Io { path: p, error }
        };
        std::fs::write(&tmp, bytes).map_err(io(&tmp))?;
        std::fs::rename(&tmp, path).map_err(io(path))
    }
}

/// The columns of a run's `metrics.csv`, by name; a missing optional column is empty.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Metrics {
    /// `charts/env_steps`
    pub env_steps: Vec<f64>,
    /// `charts/updates`
    pub updates: Vec<f64>,
    /// `perf/wall_s`
    pub wall_s: Vec<f64>,
    /// `charts/goals_per_episode` (ε-greedy training episodes)
    pub goals_per_episode: Vec<f64>,
    /// `charts/eval_goals_per_episode` (NaN in cycles without an evaluation)
    pub eval_goals_per_episode: Vec<f64>,
}

/// Reads a `metrics.csv` written by `hal train`. The error names the file,
/// the line and the column or value at fault.
pub fn read_metrics(path: &Path) -> Result<Metrics, PlotError> {
    let shown = path.display().to_string();
    let bad = |line: usize, message: String| PlotError::Metrics { path: shown.clone(), line, message };
    // bounded memory and time: a metrics file is a few MB even for long runs
    if let Ok(m) = std::fs::metadata(path) {
        if m.len() > crate::input::MAX_FILE_BYTES {
            let max = crate::input::MAX_FILE_BYTES;
            return Err(bad(1, format!("the file is {} bytes; at most {max} are read", m.len())));
        }
    }
    let mut rd = csv::Reader::from_path(path).map_err(|e| match e.into_kind() {
        csv::ErrorKind::Io(error) => PlotError::Io { path: shown.clone(), error },
        other => bad(1, format!("{other:?}")),
    })?;
    let header = rd.headers().map_err(|e| bad(1, e.to_string()))?.clone();
    let col = |name: &str| header.iter().position(|h| h == name);
    let need = |name: &str| col(name).ok_or_else(|| bad(1, format!("no column `{name}` in the header")));
    let (steps, goals) = (need("charts/env_steps")?, need("charts/goals_per_episode")?);
    let (updates, wall, eval) = (col("charts/updates"), col("perf/wall_s"), col("charts/eval_goals_per_episode"));
    let mut m = Metrics::default();
    for (i, rec) in rd.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|e| bad(line, e.to_string()))?;
        let get = |c: usize| -> Result<f64, PlotError> {
            let v = rec.get(c).ok_or_else(|| bad(line, format!("no value for `{}`", &header[c])))?;
            v.trim().parse().map_err(|_| bad(line, format!("`{v}` in column `{}` is not a number", &header[c])))
        };
        m.env_steps.push(get(steps)?);
        m.goals_per_episode.push(get(goals)?);
        for (c, dst) in [(updates, &mut m.updates), (wall, &mut m.wall_s), (eval, &mut m.eval_goals_per_episode)] {
            if let Some(c) = c {
                dst.push(get(c)?);
            }
        }
    }
    Ok(m)
}

/// Reads named columns of a metrics CSV (any `hal train` run), in the order
/// asked; the error names the file, the line and the column at fault.
pub fn read_columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>, PlotError> {
    let shown = path.display().to_string();
    let bad = |line: usize, message: String| PlotError::Metrics { path: shown.clone(), line, message };
    let mut rd = csv::Reader::from_path(path).map_err(|e| match e.into_kind() {
        csv::ErrorKind::Io(error) => PlotError::Io { path: shown.clone(), error },
        other => bad(1, format!("{other:?}")),
    })?;
    let header = rd.headers().map_err(|e| bad(1, e.to_string()))?.clone();
    let cols: Vec<usize> = names
        .iter()
        .map(|n| header.iter().position(|h| h == *n).ok_or_else(|| bad(1, format!("no column `{n}` in the header"))))
        .collect::<Result<_, _>>()?;
    let mut out = vec![Vec::new(); names.len()];
    for (i, rec) in rd.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|e| bad(line, e.to_string()))?;
        for (dst, &c) in out.iter_mut().zip(&cols) {
            let v = rec.get(c).ok_or_else(|| bad(line, format!("no value for `{}`", &header[c])))?;
            dst.push(
                v.trim().parse().map_err(|_| bad(line, format!("`{v}` in column `{}` is not a number", &header[c])))?,
            );
        }
    }
    Ok(out)
}

/// Centred moving average over `window` points (1: unchanged); NaNs are skipped.
pub fn smooth(y: &[f64], window: usize) -> Vec<f64> {
    smooth_weighted(y, &vec![1.0; y.len()], window)
}

/// Centred moving average over `window` points, each weighted by `w` (for
/// example the episodes behind a metrics row, so that a run's last row, cut
/// short by the step budget, counts for the episodes it holds); NaNs and
/// points of weight 0 are skipped. A point whose window holds no weight is
/// NaN; with `window` 1 every point of positive weight is unchanged.
pub fn smooth_weighted(y: &[f64], w: &[f64], window: usize) -> Vec<f64> {
    assert_eq!(y.len(), w.len(), "one weight per point");
    let half = window.max(1) / 2;
    (0..y.len())
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(y.len());
            let (sum, weight) = y[lo..hi]
                .iter()
                .zip(&w[lo..hi])
                .filter(|(v, &w)| v.is_finite() && w > 0.0)
                .fold((0.0, 0.0), |(s, t), (v, &w)| (s + v * w, t + w));
            if weight > 0.0 {
                sum / weight
            } else {
                f64::NAN
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_figures_get_an_axis_below_zero() {
        assert_eq!(ticks_between(-950.0, 0.0), vec![-1000.0, -800.0, -600.0, -400.0, -200.0, 0.0]);
        assert_eq!(ticks_between(-3.0, 7.0).first().copied(), Some(-4.0));
        let chart = Chart {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![Series::line("r", vec![(0.0, -1000.0), (10.0, -200.0)])],
        };
        let f = Frame::new(&chart, 800, 480);
        assert!((f.y(-1000.0) - f.bottom).abs() < 1e-9 && (f.y(0.0) - f.top).abs() < 1e-9);
        // the curve is drawn inside the frame (it was drawn below it, invisible, before)
        let png = chart.png(800, 480).unwrap();
        assert!(png.len() > 1000);
    }

    #[test]
    fn mean_and_std_interpolates_onto_the_shared_range() {
        let a = vec![(0.0, 0.0), (10.0, 10.0)];
        let b = vec![(2.0, 4.0), (6.0, 4.0), (12.0, 4.0)];
        let m = mean_and_std(&[a, b], 5);
        assert_eq!(m.iter().map(|p| p.0).collect::<Vec<_>>(), vec![2.0, 4.0, 6.0, 8.0, 10.0]);
        // at x = 2: a = 2, b = 4 → mean 3, std 1; at x = 10: a = 10, b = 4 → 7, 3
        assert!((m[0].1 - 3.0).abs() < 1e-12 && (m[0].2 - 1.0).abs() < 1e-12, "{m:?}");
        assert!((m[4].1 - 7.0).abs() < 1e-12 && (m[4].2 - 3.0).abs() < 1e-12, "{m:?}");
        assert!(mean_and_std(&[vec![(0.0, 1.0), (1.0, 1.0)], vec![(5.0, 1.0), (6.0, 1.0)]], 3).is_empty());
        let s = Series::mean("HAL", &[vec![(0.0, 1.0), (4.0, 1.0)], vec![(0.0, 3.0), (4.0, 3.0)]], 3);
        assert_eq!((s.points[1], s.spread[1]), ((2.0, 2.0), 1.0));
        assert_eq!(s.band()[1], (2.0, 1.0, 3.0));
        // three success rates 1, 1 and 0.4: mean 0.8 ± 0.28, the band clipped at 1
        let flat = |y: f64| vec![(0.0, y), (4.0, y)];
        let r = Series::mean("HAL", &[flat(1.0), flat(1.0), flat(0.4)], 3);
        let (_, lo, hi) = r.band()[0];
        assert!((lo - (0.8 - r.spread[0])).abs() < 1e-12 && hi == 1.0, "{:?}", r.band());
        let chart = Chart { title: "t".into(), x_label: "x".into(), y_label: "y".into(), series: vec![s] };
        assert!(chart.svg(400, 300).contains("<polygon"));
    }

    #[test]
    fn ticks_are_round_and_cover_the_maximum() {
        assert_eq!(ticks(7.3), vec![0.0, 2.0, 4.0, 6.0, 8.0]);
        assert_eq!(ticks(100_000.0), vec![0.0, 20e3, 40e3, 60e3, 80e3, 100e3]);
        assert_eq!((ticks(0.0).len(), ticks(0.0).last().copied()), (6, Some(1.0)));
        let t = ticks(23.0);
        assert!(*t.last().unwrap() >= 23.0 && t.len() <= 8, "{t:?}");
        assert_eq!(tick_label(40_000.0), "40k");
        assert_eq!(tick_label(2_500_000.0), "2.5M");
        assert_eq!(tick_label(0.5), "0.5");
    }

    fn chart() -> Chart {
        Chart {
            title: "curves".into(),
            x_label: "environment steps".into(),
            y_label: "goals per episode (ε 0.05)".into(),
            series: vec![
                Series::line("language", vec![(0.0, 1.0), (5e4, 3.0), (1e5, 7.0)]),
                Series::dots("one-hot", vec![(0.0, 1.0), (1e5, 2.0), (2e5, f64::NAN)]),
            ],
        }
    }

    #[test]
    fn the_png_shows_each_series_in_its_colour() {
        let bytes = chart().png(400, 300).unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (400, 300));
        let has = |c: [u8; 3]| buf.chunks(3).filter(|p| p == &c).count();
        assert!(has(PALETTE[0]) > 100, "language line");
        assert!(has(PALETTE[1]) > 100, "one-hot line");
        assert!(has([0, 0, 0]) > 500, "axes and text");
        // the language line ends top right: its last point (1e5, 7) is at the top of a 0..8 axis
        let f = Frame::new(&chart(), 400, 300);
        let (x, y) = (f.x(1e5).round() as usize, f.y(7.0).round() as usize);
        let near = (y - 2..=y + 2).flat_map(|yy| (x - 2..=x + 2).map(move |xx| (xx, yy)));
        assert!(near.into_iter().any(|(xx, yy)| buf[3 * (yy * 400 + xx)..][..3] == PALETTE[0]));
    }

    #[test]
    fn the_svg_names_series_and_escapes_text() {
        let mut c = chart();
        c.title = "a < b & c".into();
        let s = c.svg(400, 300);
        assert!(s.contains("a &lt; b &amp; c") && s.contains(">language<") && s.contains(">one-hot<"));
        assert_eq!(s.matches("<polyline").count(), 2);
        assert_eq!(s.matches("<circle").count(), 2, "two finite one-hot points");
    }

    #[test]
    fn writing_picks_the_format_by_extension() {
        let dir = std::env::temp_dir().join(format!("hal-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        chart().write(&dir.join("c.png"), 300, 200).unwrap();
        chart().write(&dir.join("c.svg"), 300, 200).unwrap();
        assert!(std::fs::read(dir.join("c.png")).unwrap().starts_with(b"\x89PNG"));
        assert!(std::fs::read_to_string(dir.join("c.svg")).unwrap().starts_with("<svg"));
        let e = chart().write(&dir.join("c.jpg"), 300, 200).unwrap_err().to_string();
        assert!(e.contains("c.jpg") && e.contains(".png or .svg"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn metrics_are_read_by_column_name_and_errors_say_where() {
        let dir = std::env::temp_dir().join(format!("hal-metrics-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("metrics.csv");
        std::fs::write(&p, "cycle,charts/goals_per_episode,charts/env_steps,charts/eval_goals_per_episode\n0,1.5,100,NaN\n1,2.5,200,3\n")
            .unwrap();
        let m = read_metrics(&p).unwrap();
        assert_eq!(m.env_steps, vec![100.0, 200.0]);
        assert_eq!(m.goals_per_episode, vec![1.5, 2.5]);
        assert!(m.eval_goals_per_episode[0].is_nan() && m.eval_goals_per_episode[1] == 3.0);
        assert!(m.updates.is_empty());
        std::fs::write(&p, "charts/env_steps,charts/goals_per_episode\n100,1\n200,x2\n").unwrap();
        let e = read_metrics(&p).unwrap_err().to_string();
        assert!(e.ends_with("metrics.csv:3: `x2` in column `charts/goals_per_episode` is not a number"), "{e}");
        std::fs::write(&p, "charts/env_steps\n100\n").unwrap();
        let e = read_metrics(&p).unwrap_err().to_string();
        assert!(e.contains(":1: no column `charts/goals_per_episode`"), "{e}");
        let e = read_metrics(&dir.join("none.csv")).unwrap_err().to_string();
        assert!(e.contains("none.csv"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn smoothing_averages_a_centred_window() {
        assert_eq!(smooth(&[1.0, 2.0, 3.0, 4.0], 3), vec![1.5, 2.0, 3.0, 3.5]);
        assert_eq!(smooth(&[1.0, f64::NAN, 3.0], 3), vec![1.0, 2.0, 3.0]);
        assert_eq!(smooth(&[1.0, 5.0], 1), vec![1.0, 5.0]);
        // a last row of 1 episode at 100 % beside rows of 20 at 10 %
        let w = smooth_weighted(&[10.0, 10.0, 100.0], &[20.0, 20.0, 1.0], 3);
        assert_eq!(w[0], 10.0);
        assert!((w[1] - (10.0 * 40.0 + 100.0) / 41.0).abs() < 1e-12 && (w[2] - 300.0 / 21.0).abs() < 1e-12, "{w:?}");
        assert!(smooth_weighted(&[1.0, 2.0], &[0.0, 0.0], 1)[0].is_nan());
    }
}
