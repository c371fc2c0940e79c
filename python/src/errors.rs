//! Python exceptions carrying the core's located diagnostics.
//!
//! Every error of the core is a `miette::Diagnostic` with labelled spans. The
//! exception's message is that diagnostic rendered exactly as the CLI and
//! the snapshot tests render it (miette's graphical handler, Unicode, no
//! colours, 100 columns), so a Python user reads the same underlined text
//! the command line prints. The one-line summary (`Display`) is kept as the
//! exception's `summary` attribute, for programs that match on it.
//!
//! The exception classes are plain Python classes (`hal/errors.py`, where
//! their docs are); this module looks them up by name when it raises one.

use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;

/// Which Python exception class an error maps to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// an instruction or program text that cannot be read
    Instruction,
    /// a scene that cannot be read
    Scene,
    /// a family file that cannot be read
    Family,
    /// a task file that cannot be read
    Task,
    /// a question without an answer on a scene
    NoAnswer,
    /// an environment error (bad action, episode over, bad configuration)
    Env,
}

impl Kind {
    const ALL: [Kind; 6] = [Kind::Instruction, Kind::Scene, Kind::Family, Kind::Task, Kind::NoAnswer, Kind::Env];

    fn name(self) -> &'static str {
        match self {
            Kind::Instruction => "InstructionError",
            Kind::Scene => "SceneError",
            Kind::Family => "FamilyError",
            Kind::Task => "TaskError",
            Kind::NoAnswer => "NoAnswerError",
            Kind::Env => "EnvError",
        }
    }
}

static CLASSES: PyOnceLock<Vec<Py<PyType>>> = PyOnceLock::new();

fn class(py: Python<'_>, kind: Kind) -> PyResult<Bound<'_, PyType>> {
    let all = CLASSES.get_or_try_init(py, || -> PyResult<_> {
        let m = py.import("hal.errors")?;
        Kind::ALL.iter().map(|k| Ok(m.getattr(k.name())?.cast_into::<PyType>()?.unbind())).collect()
    })?;
    Ok(all[Kind::ALL.iter().position(|&k| k == kind).expect("a kind")].bind(py).clone())
}

/// The diagnostic as the CLI renders it (see the module docs).
pub fn render(d: &dyn miette::Diagnostic) -> String {
    let mut s = String::new();
    match miette::GraphicalReportHandler::new_themed(miette::GraphicalTheme::unicode_nocolor())
        .with_width(100)
        .render_report(&mut s, d)
    {
        Ok(()) => s.trim_end().to_string(),
        Err(_) => d.to_string(),
    }
}

/// A Python exception of `kind` whose message is the rendered diagnostic.
pub fn err(kind: Kind, d: &dyn miette::Diagnostic) -> PyErr {
    make(kind, render(d), d.to_string())
}

/// A Python exception of `kind` with a plain message.
pub fn plain(kind: Kind, message: impl Into<String>) -> PyErr {
    let m = message.into();
    make(kind, m.clone(), m)
}

fn make(kind: Kind, message: String, summary: String) -> PyErr {
    Python::attach(|py| {
        let t = match class(py, kind) {
            Ok(t) => t,
            Err(e) => return e,
        };
        match t.call1((message,)) {
            Ok(e) => {
                let _ = e.setattr("summary", summary);
                PyErr::from_value(e)
            }
            Err(e) => e,
        }
    })
}

/// An environment error as a Python exception.
pub fn env(e: &hal::env::EnvError) -> PyErr {
    match e {
        hal::env::EnvError::Instruction(i) => err(Kind::Instruction, i),
        other => err(Kind::Env, other),
    }
}
