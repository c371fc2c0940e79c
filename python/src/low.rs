//! The low-level environment as a native object (`hal._hal.LowLevelCore`);
//! `hal.envs.LowLevelEnv` is the Gymnasium class around it.
//!
//! One `step` is one call into Rust that returns the whole Gymnasium tuple,
//! built here: the observation dict, the reward, the two flags and the info
//! dict. What does not change between steps is not rebuilt: the goal is
//! tokenized once per goal and its text made a Python string once, and the
//! texts of V_t's meanings are Python strings made once. Every array of an
//! observation or info is new at every step, so one a learner keeps is
//! never overwritten.

use crate::backend::{self, DynBackend};
use crate::errors::{self, plain, Kind};
use crate::lang::{families_arg, scene_arg};
use crate::tokens::{lang_of, Lang};
use hal::env::{ImageConfig, LowLevelConfig, LowLevelEnv, Observation, Step};
use hal::family::Family;
use hal::render::{Camera, Image, RenderOptions, Renderer};
use hal::scene::{RelationRule, Scene};
use hal::supervisor::Supervisor;
use hal::world::{ActionSpace, World, WorldConfig};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use std::sync::Arc;

/// Everything a low-level environment is built from (the arguments of
/// `hal.envs.LowLevelEnv`, checked).
pub struct LowSpec {
    pub backend: String,
    pub world: WorldConfig,
    pub config: LowLevelConfig,
    pub lang: Arc<Lang>,
}

impl LowSpec {
    /// Reads the arguments; every bad one is an error that names it.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        backend: &str,
        setting: &str,
        family: Option<&Bound<'_, PyAny>>,
        config_json: Option<&str>,
        goal_texts: Option<Vec<String>>,
        actions: &str,
        num_objects: Option<usize>,
    ) -> PyResult<LowSpec> {
        DynBackend::named(backend)?; // the name is checked once, here
        let setting = backend::setting(setting)?;
        let (families, shipped) = env_families(family, setting)?;
        let lang = lang_of(&families, shipped)?;
        let mut config: LowLevelConfig = match config_json {
            Some(j) => serde_json::from_str(j).map_err(|e| plain(Kind::Env, format!("environment config: {e}")))?,
            None => LowLevelConfig::default(),
        };
        if let Some(texts) = goal_texts {
            let mut pool = Vec::with_capacity(texts.len());
            let mut meanings = Vec::new();
            for t in &texts {
                let i = lang.set.find(t).ok_or_else(|| {
                    plain(
                        Kind::Env,
                        format!(
                            "goal_texts: `{t}` is not a text of the instruction set ({})",
                            lang.families.join(", ")
                        ),
                    )
                })?;
                pool.push(i);
                meanings.push(lang.set.instructions()[i].meaning);
            }
            meanings.sort_unstable();
            meanings.dedup();
            config.text_pool = Some(pool);
            config.goal_pool = Some(meanings);
        }
        let actions = match actions {
            "objects" => ActionSpace::Objects,
            "grid" => ActionSpace::Grid,
            other => {
                return Err(plain(Kind::Env, format!("unknown action space `{other}` (expected `objects` or `grid`)")))
            }
        };
        let mut world = WorldConfig { setting, actions, ..WorldConfig::default() };
        if let Some(k) = num_objects {
            world.num_objects = k;
        }
        // a bad world configuration fails here, with the world's message
        World::new(DynBackend::named(backend)?, world.clone()).map_err(|e| errors::err(Kind::Env, &e))?;
        if let Some(img) = &config.image {
            Renderer::with_options(
                Camera::reference(),
                img.size,
                img.size,
                RenderOptions { supersampling: img.supersampling, ..Default::default() },
            )
            .map_err(|e| errors::err(Kind::Env, &e))?;
        }
        Ok(LowSpec { backend: backend.to_string(), world, config, lang })
    }

    /// A fresh environment of this spec.
    pub fn build(&self) -> PyResult<LowLevelEnv<DynBackend>> {
        let world = World::new(DynBackend::named(&self.backend)?, self.world.clone())
            .map_err(|e| errors::err(Kind::Env, &e))?;
        let sup = Supervisor::new(self.lang.set.clone(), RelationRule::default());
        Ok(LowLevelEnv::new(world, sup, self.config.clone()))
    }

    /// Numbers per object in the state.
    pub fn k(&self) -> usize {
        self.world.num_objects
    }
}

/// The families of an environment: those given, or the setting's default
/// (as `hal rollout` chooses); and whether they are shipped ones named by name.
pub fn env_families(family: Option<&Bound<'_, PyAny>>, setting: hal::world::Setting) -> PyResult<(Vec<Family>, bool)> {
    let names_only = match family {
        None => true,
        Some(f) if f.is_none() => true,
        Some(f) => {
            let items: Vec<Bound<'_, PyAny>> = match f.cast::<PyList>() {
                Ok(l) => l.iter().collect(),
                Err(_) => vec![f.clone()],
            };
            items.iter().all(|i| i.extract::<String>().is_ok_and(|s| Family::shipped(&s).is_some()))
        }
    };
    let mut families = families_arg(family)?;
    if families.is_empty() {
        let name = match setting {
            hal::world::Setting::Standard => "clevr_standard",
            hal::world::Setting::Diverse => "clevr_diverse",
        };
        families.push(Family::shipped(name).expect("ships").clone());
    }
    Ok((families, names_only))
}

/// The goal's token ids and text, made once per goal: the ids as a vector
/// (each observation gets a new array of them: Gymnasium's checker rightly
/// refuses observations that share an array), the text as a Python string
/// (immutable, so shared).
pub struct GoalCache {
    text: String,
    ids: Vec<i64>,
    py_text: Option<Py<PyString>>,
}

impl GoalCache {
    pub fn new() -> GoalCache {
        GoalCache { text: String::new(), ids: Vec::new(), py_text: None }
    }

    /// A new ids array and the text of `text` (encoded only when it changed).
    pub fn get<'py>(
        &mut self,
        py: Python<'py>,
        lang: &Lang,
        text: &str,
    ) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyString>)> {
        if self.py_text.is_none() || self.text != text {
            self.ids = lang.encode(text)?;
            self.py_text = Some(PyString::new(py, text).unbind());
            self.text.clear();
            self.text.push_str(text);
        }
        Ok((PyArray1::from_slice(py, &self.ids), self.py_text.as_ref().expect("set").bind(py).clone()))
    }
}

/// A new `(k, f)` float32 array holding the state.
pub fn state_array<'py>(py: Python<'py>, obs: &Observation) -> Bound<'py, PyArray2<f32>> {
    let a = PyArray2::<f32>::zeros(py, [obs.k, obs.f], false);
    // SAFETY: the array was just created here and is not shared yet
    unsafe { a.as_slice_mut() }.expect("contiguous").copy_from_slice(&obs.state);
    a
}

/// A new `(h, w, 3)` float32 array holding the image.
pub fn image_array<'py>(py: Python<'py>, img: &Image) -> Bound<'py, PyArray3<f32>> {
    let a = PyArray3::<f32>::zeros(py, [img.height(), img.width(), 3], false);
    // SAFETY: as in `state_array`
    unsafe { a.as_slice_mut() }.expect("contiguous").copy_from_slice(img.data());
    a
}

/// The observation dict of `env` now: `observation` (the state, or the
/// image with `image`), `instruction` (the goal's token ids) and `text`.
pub fn obs_dict<'py>(
    py: Python<'py>,
    env: &LowLevelEnv<DynBackend>,
    obs: &Observation,
    lang: &Lang,
    cache: &mut GoalCache,
    image: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match (&obs.image, image) {
        (Some(img), true) => d.set_item(intern!(py, "observation"), image_array(py, img))?,
        _ => d.set_item(intern!(py, "observation"), state_array(py, obs))?,
    }
    let (ids, text) = cache.get(py, lang, env.goal_text())?;
    d.set_item(intern!(py, "instruction"), ids)?;
    d.set_item(intern!(py, "text"), text)?;
    Ok(d)
}

/// A renderer of the `size`² frame `render()` returns.
pub struct Frames {
    renderer: Option<Renderer>,
    image: Option<Image>,
    size: usize,
}

impl Frames {
    pub fn new(size: usize) -> Frames {
        Frames { renderer: None, image: None, size }
    }

    /// The scene as a `(size, size, 3)` uint8 array (the reference camera).
    pub fn render<'py>(
        &mut self,
        py: Python<'py>,
        scene: &Scene,
        sizes: hal::scene::ShapeSizes,
    ) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        if self.renderer.is_none() {
            let options = RenderOptions { sizes, ..Default::default() };
            let r = Renderer::with_options(Camera::reference(), self.size, self.size, options)
                .map_err(|e| errors::err(Kind::Env, &e))?;
            self.image = Some(Image::new(r.width(), r.height()));
            self.renderer = Some(r);
        }
        let (r, img) = (self.renderer.as_mut().expect("set"), self.image.as_mut().expect("set"));
        r.render_into(&scene.objects, None, img).map_err(|e| errors::err(Kind::Env, &e))?;
        let a = numpy::PyArray3::<u8>::zeros(py, [img.height(), img.width(), 3], false);
        // SAFETY: as in `state_array`
        unsafe { a.as_slice_mut() }.expect("contiguous").copy_from_slice(&img.to_rgb8());
        Ok(a)
    }
}

/// What `step` returns: `(obs, reward, terminated, truncated, info)`.
pub type StepTuple<'py, O> = (O, f64, bool, bool, Bound<'py, PyDict>);

/// The native low-level environment (see the module docs).
#[pyclass(name = "LowLevelCore", module = "hal._hal")]
pub struct LowCore {
    env: LowLevelEnv<DynBackend>,
    lang: Arc<Lang>,
    image: bool,
    cache: GoalCache,
    /// the canonical text of every meaning, as Python strings
    meaning_texts: Vec<Py<PyString>>,
    frames: Frames,
    over: bool,
}

#[pymethods]
impl LowCore {
    #[new]
    #[pyo3(signature = (backend, setting, family, config_json, goal_texts, actions, num_objects, image))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        backend: &str,
        setting: &str,
        family: Option<&Bound<'_, PyAny>>,
        config_json: Option<&str>,
        goal_texts: Option<Vec<String>>,
        actions: &str,
        num_objects: Option<usize>,
        image: bool,
    ) -> PyResult<LowCore> {
        let mut spec = LowSpec::new(backend, setting, family, config_json, goal_texts, actions, num_objects)?;
        if image && spec.config.image.is_none() {
            spec.config.image = Some(ImageConfig::default());
        }
        let env = spec.build()?;
        let lang = spec.lang.clone();
        let meaning_texts =
            (0..lang.set.meanings().len()).map(|m| PyString::new(py, lang.set.text_of(m)).unbind()).collect();
        Ok(LowCore { env, lang, image, cache: GoalCache::new(), meaning_texts, frames: Frames::new(64), over: true })
    }

    /// Number of actions.
    #[getter]
    fn num_actions(&self) -> usize {
        self.env.num_actions()
    }

    /// Number of objects (rows of the state).
    #[getter]
    fn num_objects(&self) -> usize {
        self.env.world().config().num_objects
    }

    /// Numbers per object in the state.
    #[getter]
    fn features(&self) -> usize {
        hal::env::FEATURES
    }

    /// Width of the token-id array.
    #[getter]
    fn max_tokens(&self) -> usize {
        self.lang.max_len
    }

    /// Size of the vocabulary (ids 1..=n; 0 is padding, n + 1 an unknown word).
    #[getter]
    fn vocabulary_size(&self) -> usize {
        self.lang.words.len()
    }

    /// The vocabulary: token → id.
    fn vocabulary(&self) -> std::collections::BTreeMap<String, i64> {
        self.lang.vocab.iter().map(|(k, v)| (k.clone(), *v)).collect()
    }

    /// Every character of the set's texts, and the longest text's length.
    fn charset(&self) -> (String, usize) {
        (self.lang.charset.clone(), self.lang.max_chars)
    }

    /// The image side (pixels) when the environment observes images.
    #[getter]
    fn image_size(&self) -> Option<usize> {
        self.image.then(|| self.env.config().image.map_or(64, |c| c.size))
    }

    /// Number of meanings (goal ids are meaning indices).
    #[getter]
    fn num_meanings(&self) -> usize {
        self.lang.set.meanings().len()
    }

    /// Number of texts of the instruction set.
    #[getter]
    fn num_texts(&self) -> usize {
        self.lang.set.len()
    }

    /// The canonical text of meaning `m`.
    fn meaning_text(&self, m: usize) -> PyResult<String> {
        self.check_meaning(m)?;
        Ok(self.lang.set.text_of(m).to_string())
    }

    /// Every text of meaning `m` (its paraphrases).
    fn meaning_texts(&self, m: usize) -> PyResult<Vec<String>> {
        self.check_meaning(m)?;
        Ok(self.lang.set.instructions().iter().filter(|i| i.meaning == m).map(|i| i.text.clone()).collect())
    }

    /// The meaning of an instruction text of the set (`None` when it is not one).
    fn meaning_of(&self, text: &str) -> Option<usize> {
        self.lang.set.find(text).map(|i| self.lang.set.instructions()[i].meaning)
    }

    /// `text` as token ids (padded to `max_tokens`).
    fn encode<'py>(&self, py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyArray1<i64>>> {
        Ok(PyArray1::from_vec(py, self.lang.encode(text)?))
    }

    /// A new episode: the world reset with `seed` (the Rust env's `reset(seed)`),
    /// or on `scene`; with `goal`, that statement is the goal until the next reset.
    #[pyo3(signature = (seed, scene = None, goal = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
        scene: Option<&Bound<'py, PyAny>>,
        goal: Option<&str>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
        let (obs, info) = match scene {
            Some(s) if !s.is_none() => {
                let s = scene_arg(py, s)?;
                self.env.reset_to(&s, seed).map_err(|e| errors::env(&e))?
            }
            _ => self.env.reset(seed),
        };
        self.over = false;
        if let Some(g) = goal {
            self.set_goal(g)?;
        }
        let obs = obs_dict(py, &self.env, &obs, &self.lang, &mut self.cache, self.image)?;
        let d = PyDict::new(py);
        d.set_item(intern!(py, "goal"), info.goal.map_or(-1, |g| g as i64))?;
        d.set_item(intern!(py, "goal_text"), self.env.goal_text())?;
        d.set_item(intern!(py, "t"), 0)?;
        d.set_item(intern!(py, "goals_reached"), 0)?;
        Ok((obs, d))
    }

    /// Fixes the goal to a statement (any the grammar accepts) until the next reset.
    fn set_goal(&mut self, text: &str) -> PyResult<()> {
        self.lang.encode(text)?; // fits the observation
        self.env.set_goal_text(text).map_err(|e| errors::env(&e))
    }

    /// One push: `(obs, reward, terminated, truncated, info)`.
    fn step<'py>(&mut self, py: Python<'py>, action: i64) -> PyResult<StepTuple<'py, Bound<'py, PyDict>>> {
        if self.over {
            return Err(plain(Kind::Env, "the episode is over: call reset() before step()"));
        }
        let n = self.env.num_actions();
        if action < 0 || action as usize >= n {
            return Err(plain(Kind::Env, format!("action {action} is out of range: this world has {n} actions")));
        }
        let goal_text = self.cache_goal_text(py)?;
        let step = self.env.step(action as usize).map_err(|e| errors::env(&e))?;
        self.over = step.truncated || step.terminated;
        let obs = obs_dict(py, &self.env, &step.obs, &self.lang, &mut self.cache, self.image)?;
        let info = info_dict(py, &step, goal_text, &self.meaning_texts)?;
        Ok((obs, f64::from(step.reward), step.terminated, step.truncated, info))
    }

    /// The scripted oracle's action for the current goal (`None` when the goal
    /// is not a relation goal it understands).
    fn oracle_action(&mut self) -> Option<usize> {
        self.env.oracle_action(&hal::env::oracle::Oracle::new(RelationRule::default()))
    }

    /// The scene now.
    fn scene(&self) -> crate::lang::PyScene {
        crate::lang::PyScene { scene: self.env.world().scene().clone() }
    }

    /// The goal now: `(meaning or None, text)`.
    fn goal(&self) -> (Option<usize>, String) {
        (self.env.goal(), self.env.goal_text().to_string())
    }

    /// The meanings applicable to the scene within the goal pool (Ω(s)).
    fn applicable_goals(&self) -> Vec<usize> {
        self.env.applicable_goals().to_vec()
    }

    /// The meanings that hold now (Ψ of every meaning).
    fn holding(&self) -> Vec<usize> {
        self.env.supervisor().truth().iter().collect()
    }

    /// The 64 × 64 frame of the scene (uint8, the reference camera).
    fn render<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        let sizes = self.env.world().config().sizes;
        self.frames.render(py, self.env.world().scene(), sizes)
    }

    /// The backend's name.
    #[getter]
    fn backend(&self) -> &'static str {
        hal_physics::Backend::name(self.env.world().backend())
    }
}

impl LowCore {
    fn check_meaning(&self, m: usize) -> PyResult<()> {
        let n = self.lang.set.meanings().len();
        if m >= n {
            return Err(plain(Kind::Env, format!("meaning {m} is out of range: the instruction set has {n}")));
        }
        Ok(())
    }

    /// The text the goal is read as now, as a Python string (from the cache).
    fn cache_goal_text<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyString>> {
        Ok(self.cache.get(py, &self.lang, self.env.goal_text())?.1)
    }
}

/// The info dict of a step (see `hal.envs.LowLevelEnv`).
fn info_dict<'py>(
    py: Python<'py>,
    step: &Step,
    goal_text: Bound<'py, PyString>,
    meaning_texts: &[Py<PyString>],
) -> PyResult<Bound<'py, PyDict>> {
    let i = &step.info;
    let d = PyDict::new(py);
    d.set_item(intern!(py, "goal"), i.goal.map_or(-1, |g| g as i64))?;
    d.set_item(intern!(py, "goal_text"), goal_text)?;
    d.set_item(intern!(py, "goal_achieved"), i.goal_achieved)?;
    d.set_item(intern!(py, "goal_reached"), i.goal_reached)?;
    d.set_item(intern!(py, "achieved"), PyList::new(py, &i.achieved)?)?;
    d.set_item(intern!(py, "achieved_texts"), PyList::new(py, i.achieved.iter().map(|&m| meaning_texts[m].bind(py)))?)?;
    d.set_item(intern!(py, "moved"), PyList::new(py, &i.unary)?)?;
    d.set_item(intern!(py, "displacement"), PyArray1::from_slice(py, &i.displacement))?;
    d.set_item(intern!(py, "object"), i.object.map_or(-1, |o| o as i64))?;
    d.set_item(intern!(py, "goals_reached"), i.goals_reached)?;
    d.set_item(intern!(py, "t"), i.t)?;
    Ok(d)
}
