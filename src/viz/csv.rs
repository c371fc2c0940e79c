//! [`CsvLogger`]: rollout steps and scalar curves as two CSV files.
//!
//! The steps file has one row per [`Logger::log_step`] with the columns
//! `episode,step,instruction,reward,achieved` (`achieved` is the size of the
//! achieved set V_t, paper §4.2); the scalars file has one row per
//! [`Logger::log_scalar`] with `name,step,value`, long format, so that any
//! number of curves share one file. Both carry a header row, written on the
//! first call (or flush), so even an empty log is a CSV with its columns. The `csv` crate
//! does the quoting (instructions contain commas and semicolons), and floats
//! are written in their shortest round-trip form, so reading a file back
//! gives the exact values logged.

use super::{check_scalar_step, validate_metric_name, Logger, Sequencer, StepRecord, TableView, VizError};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// One row of the steps file.
#[derive(serde::Serialize)]
struct StepRow<'a> {
    episode: u64,
    step: u64,
    instruction: &'a str,
    reward: f64,
    achieved: usize,
}

/// One row of the scalars file.
#[derive(serde::Serialize)]
struct ScalarRow<'a> {
    name: &'a str,
    step: u64,
    value: f64,
}

/// Writes steps and scalars to two CSV outputs (files by default).
#[derive(Debug)]
pub struct CsvLogger<W: Write = File> {
    steps: ::csv::Writer<W>,
    scalars: ::csv::Writer<W>,
    steps_name: PathBuf,
    scalars_name: PathBuf,
    seq: Sequencer,
    headers_written: bool,
}

const STEP_HEADER: [&str; 5] = ["episode", "step", "instruction", "reward", "achieved"];
const SCALAR_HEADER: [&str; 3] = ["name", "step", "value"];

impl CsvLogger<File> {
    /// Creates (truncates) the two files.
    pub fn create(steps: impl AsRef<Path>, scalars: impl AsRef<Path>) -> Result<CsvLogger<File>, VizError> {
        let open = |p: &Path| File::create(p).map_err(|source| VizError::Io { path: p.to_path_buf(), source });
        let (sp, cp) = (steps.as_ref(), scalars.as_ref());
        let mut log = CsvLogger::from_writers(open(sp)?, open(cp)?);
        log.steps_name = sp.to_path_buf();
        log.scalars_name = cp.to_path_buf();
        Ok(log)
    }

    /// Creates `steps.csv` and `scalars.csv` in a run directory (which must exist).
    pub fn in_dir(dir: impl AsRef<Path>) -> Result<CsvLogger<File>, VizError> {
        let dir = dir.as_ref();
        CsvLogger::create(dir.join("steps.csv"), dir.join("scalars.csv"))
    }
}

impl<W: Write> CsvLogger<W> {
    /// Writes to the given outputs; errors name them `<steps writer>` and `<scalars writer>`.
    pub fn from_writers(steps: W, scalars: W) -> CsvLogger<W> {
        CsvLogger {
            steps: ::csv::WriterBuilder::new().has_headers(false).from_writer(steps),
            scalars: ::csv::WriterBuilder::new().has_headers(false).from_writer(scalars),
            steps_name: PathBuf::from("<steps writer>"),
            scalars_name: PathBuf::from("<scalars writer>"),
            seq: Sequencer::default(),
            headers_written: false,
        }
    }

    /// Writes both header rows once, so that even an empty log is a valid CSV with its columns.
    fn ensure_headers(&mut self) -> Result<(), VizError> {
        if !self.headers_written {
            self.steps
                .write_record(STEP_HEADER)
                .map_err(|source| VizError::Csv { path: self.steps_name.clone(), source })?;
            self.scalars
                .write_record(SCALAR_HEADER)
                .map_err(|source| VizError::Csv { path: self.scalars_name.clone(), source })?;
            self.headers_written = true;
        }
        Ok(())
    }

    /// Flushes and returns the two outputs (steps, scalars).
    pub fn into_inner(mut self) -> Result<(W, W), VizError> {
        self.ensure_headers()?;
        let CsvLogger { steps, scalars, steps_name, scalars_name, .. } = self;
        let unwrap = |w: ::csv::Writer<W>, path: PathBuf| {
            w.into_inner().map_err(|e| VizError::Io {
                path,
                source: std::io::Error::new(e.error().kind(), e.error().to_string()),
            })
        };
        Ok((unwrap(steps, steps_name)?, unwrap(scalars, scalars_name)?))
    }
}

impl<W: Write> Logger for CsvLogger<W> {
    fn begin_episode(&mut self, episode: u64, table: &TableView) -> Result<(), VizError> {
        table.validate()?;
        self.seq.begin(episode)
    }

    fn log_step(&mut self, r: &StepRecord<'_>) -> Result<(), VizError> {
        self.seq.step(r)?;
        self.ensure_headers()?;
        let row = StepRow {
            episode: r.episode,
            step: r.step,
            instruction: r.instruction,
            reward: r.reward,
            achieved: r.achieved.len(),
        };
        self.steps.serialize(row).map_err(|source| VizError::Csv { path: self.steps_name.clone(), source })
    }

    fn log_scalar(&mut self, name: &str, step: u64, value: f64) -> Result<(), VizError> {
        validate_metric_name(name)?;
        check_scalar_step(step)?;
        self.ensure_headers()?;
        self.scalars
            .serialize(ScalarRow { name, step, value })
            .map_err(|source| VizError::Csv { path: self.scalars_name.clone(), source })
    }

    fn flush(&mut self) -> Result<(), VizError> {
        self.ensure_headers()?;
        self.steps.flush().map_err(|source| VizError::Io { path: self.steps_name.clone(), source })?;
        self.scalars.flush().map_err(|source| VizError::Io { path: self.scalars_name.clone(), source })
    }
}
