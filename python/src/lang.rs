//! The language as functions: parse, Ψ (`check`), Ω (`describe`), CLEVR
//! answers, programs, scenes and instruction families.
//!
//! Each function does what the CLI command of the same name does, with the
//! same lexicon rules (the CLEVR lexicon, extended by the words of the
//! families given), the same checks (a scene must satisfy what the families
//! `assume` of every object) and the same located errors.
//!
//! Scenes are accepted in three forms wherever a scene is expected: a
//! [`PyScene`], a `dict` in the project's scene format (`{"objects": [...]}`,
//! our `position` or CLEVR's `3d_coords`, optional `relationships` and
//! `directions`), or JSON text. A dict is written out as indented JSON
//! before it is read, so an error names the line of the bad field.

use crate::errors::{err, plain, Kind};
use hal::family::{Family, InstructionSet, Split, SplitKind};
use hal::lang::{self, Lexicon};
use hal::program::{Program, Value};
use hal::scene::{RelationGraph, RelationRule, Scene};
use hal::supervisor::Supervisor;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};

/// A typed functional program (CLEVR's operations). `str(p)` is the pipeline
/// text (`scene | filter_color[red] | ... | exist`); `p.nodes()` the CLEVR
/// JSON node list; programs compare equal when they mean the same thing.
#[pyclass(name = "Program", module = "hal", frozen, eq, hash)]
#[derive(Clone, PartialEq, Eq, Hash)]
pub struct PyProgram {
    pub program: Program,
}

#[pymethods]
impl PyProgram {
    /// Read a program in the pipeline text form (`hal parse`'s output).
    #[staticmethod]
    fn from_text(text: &str) -> PyResult<PyProgram> {
        text.parse::<Program>().map(|program| PyProgram { program }).map_err(|e| err(Kind::Instruction, &e))
    }

    /// Read a program from CLEVR's JSON node list (a list of dicts, or its JSON text).
    #[staticmethod]
    fn from_clevr(py: Python<'_>, nodes: &Bound<'_, PyAny>) -> PyResult<PyProgram> {
        let text = match nodes.cast::<PyString>() {
            Ok(s) => s.to_string(),
            Err(_) => py.import("json")?.call_method1("dumps", (nodes,))?.extract()?,
        };
        Program::from_clevr_json(&text)
            .map(|program| PyProgram { program })
            .map_err(|e| plain(Kind::Instruction, format!("CLEVR program: {e}")))
    }

    /// CLEVR's JSON node list: one dict per operation (`function`, `inputs`, `value_inputs`).
    fn nodes(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, &self.program.to_clevr_json())
    }

    /// What the program computes: `bool`, `int`, `object`, `objects` or an attribute name.
    #[getter]
    fn output_type(&self) -> String {
        match self.program.output_type() {
            hal::program::Type::Bool => "bool".into(),
            hal::program::Type::Int => "int".into(),
            hal::program::Type::Object => "object".into(),
            hal::program::Type::Objects => "objects".into(),
            hal::program::Type::Value(a) => a.to_string(),
        }
    }

    /// Number of operations.
    fn __len__(&self) -> usize {
        self.program.nodes().len()
    }

    /// Ψ: whether the (Boolean) program holds on `scene` (a question without
    /// an answer does not hold).
    #[pyo3(signature = (scene, rule = "cone"))]
    fn holds(&self, py: Python<'_>, scene: &Bound<'_, PyAny>, rule: &str) -> PyResult<bool> {
        let s = scene_arg(py, scene)?;
        Ok(self.program.holds(&RelationGraph::new(&s, &relation_rule(rule)?)))
    }

    /// The program's value on `scene` (as [`answer`] gives it).
    #[pyo3(signature = (scene, rule = "cone"))]
    fn eval(&self, py: Python<'_>, scene: &Bound<'_, PyAny>, rule: &str) -> PyResult<Py<PyAny>> {
        let s = scene_arg(py, scene)?;
        let g = RelationGraph::new(&s, &relation_rule(rule)?);
        let v = self
            .program
            .eval(&g)
            .map_err(|e| plain(Kind::NoAnswer, format!("the program has no answer on this scene: {e}")))?;
        value_to_py(py, v)
    }

    fn __str__(&self) -> String {
        self.program.to_string()
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!("Program({})", PyString::new(py, &self.program.to_string()).repr()?))
    }
}

/// A scene: objects with attributes and positions (the project's scene format).
#[pyclass(name = "Scene", module = "hal", frozen)]
#[derive(Clone)]
pub struct PyScene {
    pub scene: Scene,
}

#[pymethods]
impl PyScene {
    /// A scene from a dict in the scene format, or from JSON text.
    #[new]
    fn new(py: Python<'_>, scene: &Bound<'_, PyAny>) -> PyResult<PyScene> {
        Ok(PyScene { scene: scene_arg(py, scene)? })
    }

    /// Read a scene from JSON text; `name` labels errors (a file name).
    #[staticmethod]
    #[pyo3(signature = (text, name = "scene.json"))]
    fn from_json(text: &str, name: &str) -> PyResult<PyScene> {
        Scene::from_json_named(name, text).map(|scene| PyScene { scene }).map_err(|e| err(Kind::Scene, &e))
    }

    /// Read a scene file (JSON).
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<PyScene> {
        let text = hal::input::read_text(&path).map_err(|e| err(Kind::Scene, &e))?;
        PyScene::from_json(&text, &path.display().to_string())
    }

    /// A scene from a dict in the scene format.
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<PyScene> {
        Ok(PyScene { scene: scene_from_mapping(py, d)? })
    }

    /// The scene as JSON text (what `from_json` reads back equal).
    fn to_json(&self) -> String {
        self.scene.to_json()
    }

    /// The scene as a dict in the scene format.
    fn to_dict(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        py.import("json")?.call_method1("loads", (self.scene.to_json(),)).map(Bound::unbind)
    }

    /// Number of objects.
    fn __len__(&self) -> usize {
        self.scene.len()
    }

    fn __repr__(&self) -> String {
        let objs: Vec<String> = self.scene.objects.iter().map(hal::world::object_name).collect();
        format!("Scene([{}])", objs.join(", "))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyScene>().is_ok_and(|o| o.get().scene == self.scene)
    }
}

/// An instruction family: vocabulary, paraphrases, slots and templates (a
/// `.family` file, or a shipped one by name).
#[pyclass(name = "Family", module = "hal", frozen)]
pub struct PyFamily {
    pub family: Family,
    set: std::sync::OnceLock<InstructionSet>,
}

impl PyFamily {
    pub fn of(family: Family) -> PyFamily {
        PyFamily { family, set: std::sync::OnceLock::new() }
    }

    /// The family's instruction set (enumerated once).
    pub fn set(&self) -> PyResult<&InstructionSet> {
        if let Some(s) = self.set.get() {
            return Ok(s);
        }
        let s = self.family.instructions().map_err(|e| err(Kind::Family, &e))?;
        Ok(self.set.get_or_init(|| s))
    }
}

#[pymethods]
impl PyFamily {
    /// A shipped family by name (`clevr`, `clevr_standard`, `clevr_diverse`,
    /// `clevr_diverse_colors`), or a family file by path.
    #[new]
    fn new(name_or_path: std::path::PathBuf) -> PyResult<PyFamily> {
        let s = name_or_path.to_string_lossy();
        Family::resolve(&s).map(PyFamily::of).map_err(|e| err(Kind::Family, &e))
    }

    /// Read a family file.
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<PyFamily> {
        Family::load(&path).map(PyFamily::of).map_err(|e| err(Kind::Family, &e))
    }

    /// A shipped family by name.
    #[staticmethod]
    fn shipped(name: &str) -> PyResult<PyFamily> {
        match Family::shipped(name) {
            Some(f) => Ok(PyFamily::of(f.clone())),
            None => Err(plain(
                Kind::Family,
                format!(
                    "unknown family `{name}` (shipped: {})",
                    hal::family::SHIPPED.iter().map(|s| s.0).collect::<Vec<_>>().join(", ")
                ),
            )),
        }
    }

    /// Parse family-file text; `name` labels errors.
    #[staticmethod]
    #[pyo3(signature = (text, name = "<string>"))]
    fn parse(text: &str, name: &str) -> PyResult<PyFamily> {
        Family::parse(name, text).map(PyFamily::of).map_err(|e| err(Kind::Family, &e))
    }

    /// The names of the shipped families.
    #[staticmethod]
    fn shipped_names() -> Vec<&'static str> {
        hal::family::SHIPPED.iter().map(|s| s.0).collect()
    }

    #[getter]
    fn name(&self) -> &str {
        &self.family.name
    }

    #[getter]
    fn description(&self) -> &str {
        &self.family.description
    }

    /// Every surface form with its program, in enumeration order (`hal family expand`).
    #[pyo3(signature = (limit = None))]
    fn expand(&self, limit: Option<usize>) -> PyResult<Vec<(String, PyProgram)>> {
        let set = self.set()?;
        Ok(set
            .instructions()
            .iter()
            .take(limit.unwrap_or(usize::MAX))
            .map(|i| (i.text.clone(), PyProgram { program: set.meanings()[i.meaning].program.clone() }))
            .collect())
    }

    /// Every surface form, in enumeration order (the indices the environments use).
    fn texts(&self) -> PyResult<Vec<String>> {
        Ok(self.set()?.instructions().iter().map(|i| i.text.clone()).collect())
    }

    /// The distinct meanings: `(canonical text, program)` each.
    fn meanings(&self) -> PyResult<Vec<(String, PyProgram)>> {
        let set = self.set()?;
        Ok(set
            .meanings()
            .iter()
            .enumerate()
            .map(|(m, meaning)| (set.text_of(m).to_string(), PyProgram { program: meaning.program.clone() }))
            .collect())
    }

    /// The train/test split of the family's texts (`hal family split`):
    /// `kind` is `standard` (seeded random 70/30), `systematic` (the meanings
    /// anchored on the held-out word) or `systematic_any_form`. Returns
    /// `(train_texts, test_texts)`.
    #[pyo3(signature = (kind = "standard", seed = 0))]
    fn split(&self, kind: &str, seed: u64) -> PyResult<(Vec<String>, Vec<String>)> {
        let kind: SplitKind = kind.parse().map_err(|e: String| plain(Kind::Family, e))?;
        let set = self.set()?;
        let s = Split::of_family(&self.family, set, kind, seed);
        let texts = |v: &[usize]| v.iter().map(|&i| set.instructions()[i].text.clone()).collect();
        Ok((texts(&s.train), texts(&s.test)))
    }

    /// Check that every surface form parses to its template's program
    /// (`hal family verify`); returns the number of texts checked.
    fn verify(&self) -> PyResult<usize> {
        self.family.verify().map_err(|e| plain(Kind::Family, e))
    }

    /// Raise `SceneError` when an object of `scene` breaks what the family
    /// `assume`s of every object (the message underlines the `assume`).
    fn check_scene(&self, py: Python<'_>, scene: &Bound<'_, PyAny>) -> PyResult<()> {
        let s = scene_arg(py, scene)?;
        self.family.check_scene(&s).map_err(|e| err(Kind::Scene, &e))
    }

    /// Number of surface forms.
    fn __len__(&self) -> PyResult<usize> {
        Ok(self.set()?.len())
    }

    fn __repr__(&self) -> String {
        format!("Family({:?})", self.family.name)
    }
}

/// Parse an instruction into its typed program (`hal parse`). With
/// `family`, the families' words are known too.
#[pyfunction]
#[pyo3(signature = (text, family = None))]
pub fn parse(text: &str, family: Option<&Bound<'_, PyAny>>) -> PyResult<PyProgram> {
    let families = families_arg(family)?;
    let program = if families.is_empty() { lang::parse(text) } else { lang::parse_with(text, &lexicon(&families)) };
    program.map(|program| PyProgram { program }).map_err(|e| err(Kind::Instruction, &e))
}

/// Ψ: whether the statement `text` holds on `scene` (`hal check`). With
/// `family`, its words are known, and the scene must satisfy what it assumes.
/// With `before`, the scene before a step, it is checked over the transition
/// from `before` to `scene`, as a motion goal ("Push the red ball left of
/// where it was") must be; an object moved when its centre travelled more
/// than `threshold` (m). A motion goal without `before` raises `NoAnswerError`.
#[pyfunction]
#[pyo3(signature = (scene, text, family = None, rule = "cone", before = None, threshold = 0.05))]
pub fn check(
    py: Python<'_>,
    scene: &Bound<'_, PyAny>,
    text: &str,
    family: Option<&Bound<'_, PyAny>>,
    rule: &str,
    before: Option<&Bound<'_, PyAny>>,
    threshold: f64,
) -> PyResult<bool> {
    let rule = relation_rule(rule)?;
    let families = families_arg(family)?;
    let s = scene_arg(py, scene)?;
    let p = lang::parse_with(text, &lexicon(&families)).map_err(|e| err(Kind::Instruction, &e))?;
    for f in &families {
        f.check_scene(&s).map_err(|e| err(Kind::Scene, &e))?;
    }
    let g = match before {
        Some(b) => {
            let s0 = scene_arg(py, b)?;
            for f in &families {
                f.check_scene(&s0).map_err(|e| err(Kind::Scene, &e))?;
            }
            RelationGraph::try_transition(&s0, &s, &rule, threshold).map_err(|e| plain(Kind::Scene, e.to_string()))?
        }
        None => RelationGraph::new(&s, &rule),
    };
    p.try_holds(&g).map_err(|e| {
        let report =
            miette::Report::new(e.located("instruction", text)).wrap_err("give the scene before the step: before=");
        err(Kind::NoAnswer, report.as_ref())
    })
}

/// Ω: the meanings of `family` that apply to `scene`, each as `(canonical
/// text, truth)` (`hal describe`); `all_forms` gives every surface form,
/// `true_only` only the true ones.
#[pyfunction]
#[pyo3(signature = (scene, family = None, true_only = false, all_forms = false, rule = "cone"))]
pub fn describe(
    py: Python<'_>,
    scene: &Bound<'_, PyAny>,
    family: Option<&Bound<'_, PyAny>>,
    true_only: bool,
    all_forms: bool,
    rule: &str,
) -> PyResult<Vec<(String, bool)>> {
    let rule = relation_rule(rule)?;
    let mut families = families_arg(family)?;
    if families.is_empty() {
        families.push(Family::shipped("clevr_standard").expect("ships").clone());
    }
    let mut set = InstructionSet::default();
    for f in &families {
        set.extend(&f.instructions().map_err(|e| err(Kind::Family, &e))?);
    }
    let s = scene_arg(py, scene)?;
    let mut sup = Supervisor::new(set, rule);
    let rows = if all_forms { sup.describe_texts(&s) } else { sup.describe(&s) }.map_err(|e| err(Kind::Scene, &e))?;
    let set = sup.instructions();
    Ok(rows
        .into_iter()
        .filter(|&(_, t)| t || !true_only)
        .map(|(i, t)| {
            let text = if all_forms { set.instructions()[i].text.clone() } else { set.text_of(i).to_string() };
            (text, t)
        })
        .collect())
}

/// The answer to a CLEVR question on `scene` (`hal answer`): a `bool` for
/// yes/no questions, an `int` for counts, a `str` for attribute values. A
/// question without an answer raises `NoAnswerError`, underlining the words
/// that had to name one object.
#[pyfunction]
#[pyo3(signature = (scene, question, rule = "cone"))]
pub fn answer(py: Python<'_>, scene: &Bound<'_, PyAny>, question: &str, rule: &str) -> PyResult<Py<PyAny>> {
    let rule = relation_rule(rule)?;
    let s = scene_arg(py, scene)?;
    let p = lang::parse(question).map_err(|e| err(Kind::Instruction, &e))?;
    let v = p.eval(&RelationGraph::new(&s, &rule)).map_err(|e| {
        // the CLI's report: the located error, wrapped
        let report =
            miette::Report::new(e.located("question", question)).wrap_err("the question has no answer on this scene");
        err(Kind::NoAnswer, report.as_ref())
    })?;
    value_to_py(py, v)
}

/// The relation rule called `name`: `cone` (CLEVR-Robot's, the default) or `clevr` (CLEVR v1.0's).
pub fn relation_rule(name: &str) -> PyResult<RelationRule> {
    match name {
        "cone" => Ok(RelationRule::default()),
        "clevr" => Ok(RelationRule::clevr()),
        other => Err(plain(Kind::Env, format!("unknown relation rule `{other}` (expected `cone` or `clevr`)"))),
    }
}

/// The CLEVR lexicon and the families' words (as the CLI builds it).
pub fn lexicon(families: &[Family]) -> Lexicon {
    let mut lex = Family::clevr().lexicon.clone();
    for f in families {
        lex.extend(&f.lexicon);
    }
    lex
}

/// Families from `None`, a name or path, a `Family`, or a list of those.
pub fn families_arg(arg: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<Family>> {
    let Some(arg) = arg else { return Ok(Vec::new()) };
    if arg.is_none() {
        return Ok(Vec::new());
    }
    if let Ok(list) = arg.cast::<PyList>() {
        let mut out = Vec::new();
        for item in list.iter() {
            out.extend(families_arg(Some(&item))?);
        }
        return Ok(out);
    }
    if let Ok(f) = arg.cast::<PyFamily>() {
        return Ok(vec![f.get().family.clone()]);
    }
    let path: std::path::PathBuf = arg.extract().map_err(|_| {
        plain(Kind::Family, format!("a family is a name, a path or a hal.Family, not {}", type_name(arg)))
    })?;
    Family::resolve(&path.to_string_lossy()).map(|f| vec![f]).map_err(|e| err(Kind::Family, &e))
}

/// The instruction set of the families (in order).
pub fn instruction_set(families: &[Family]) -> PyResult<InstructionSet> {
    let mut set = InstructionSet::default();
    for f in families {
        set.extend(&f.instructions().map_err(|e| err(Kind::Family, &e))?);
    }
    Ok(set)
}

/// A scene from a `Scene`, a dict or JSON text (see the module docs).
pub fn scene_arg(py: Python<'_>, arg: &Bound<'_, PyAny>) -> PyResult<Scene> {
    if let Ok(s) = arg.cast::<PyScene>() {
        return Ok(s.get().scene.clone());
    }
    if let Ok(s) = arg.cast::<PyString>() {
        return Scene::from_json_named("scene.json", s.to_str()?).map_err(|e| err(Kind::Scene, &e));
    }
    if arg.cast::<PyDict>().is_ok() || arg.hasattr("keys")? {
        return scene_from_mapping(py, arg);
    }
    Err(plain(Kind::Scene, format!("a scene is a hal.Scene, a dict or JSON text, not {}", type_name(arg))))
}

fn scene_from_mapping(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<Scene> {
    let json = py.import("json")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("indent", 1)?;
    let text: String = json
        .call_method("dumps", (d,), Some(&kwargs))
        .map_err(|e| plain(Kind::Scene, format!("the scene dict is not JSON data: {e}")))?
        .extract()?;
    Scene::from_json_named("scene", &text).map_err(|e| err(Kind::Scene, &e))
}

fn type_name(o: &Bound<'_, PyAny>) -> String {
    o.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

/// A program value as a Python value.
pub fn value_to_py(py: Python<'_>, v: Value) -> PyResult<Py<PyAny>> {
    Ok(match v {
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any().unbind(),
        Value::Int(n) => n.into_pyobject(py)?.into_any().unbind(),
        Value::Attr(a) => a.name().into_pyobject(py)?.into_any().unbind(),
        Value::Object(i) => i.into_pyobject(py)?.into_any().unbind(),
        Value::Objects(s) => PyList::new(py, s.iter())?.into_any().unbind(),
    })
}

/// A JSON value as Python data.
pub fn json_to_py(py: Python<'_>, v: &serde_json::Value) -> PyResult<Py<PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),)).map(Bound::unbind)
}
