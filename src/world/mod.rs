//! The CLEVR-Robot world (paper Appendix D): objects on a walled table, a
//! physics [`Backend`], the reference reset rules and the push action spaces.
//!
//! A [`World`] owns a backend and the [`Scene`] it simulates: attributes come
//! from the [`Setting`], positions from the backend after every push. It knows
//! nothing of instructions; the environments in [`crate::env`] put the
//! supervisor on top.
//!
//! - **Settings** (docs/design.md §3): *standard* — `k` large rubber spheres (the
//!   five reference colours red, blue, green, purple, cyan, then gray, brown,
//!   yellow for `k > 5`); *diverse* — `k` distinct (colour, shape) pairs drawn
//!   without repetition from the 5 colours × 3 shapes at every reset.
//! - **Reset**: centres uniform in x ∈ [−0.5, 0.5], y ∈ [−0.3, 0.5] with a
//!   surface gap ≥ 0.1 between bounding discs, resampled until valid
//!   ([`ResetRegion`]), *cut to the positions where an object lies wholly
//!   inside the walls* (x ∈ [−0.47, 0.47], y ∈ [−0.17, 0.5] for radius 0.13).
//!   The reference samples y from −0.3, where its back wall is, and lets
//!   MuJoCo push the ball out of the wall on the first step; we do not start
//!   a scene inside a wall ([`World::effective_region`]). Every reset reloads
//!   the backend, so a world's behaviour after `reset(seed)` depends on the
//!   seed only, not on its past.
//! - **Actions** ([`ActionSpace`]): `Objects` — object `o` × 8 directions,
//!   index `8·o + d` (40 for five objects), the pusher placed 0.15 behind the
//!   object's centre ("perfect" pushes); `Grid` — the image setting's 800
//!   actions, index `(d·10 + i)·10 + j`, the pusher starting at
//!   (−0.7 + 0.14·i, −0.35 + 0.12·j). Directions are [`Direction`]'s order
//!   E, N, W, S, NE, NW, SE, SW; every push drives the pusher for 0.4 s.
//!
//! ```
//! use hal::world::{World, WorldConfig};
//! use hal_kinematic::{KinematicBackend, KinematicConfig};
//! let mut world = World::new(KinematicBackend::new(KinematicConfig::default()), WorldConfig::default()).unwrap();
//! world.reset(7).unwrap();
//! assert_eq!(world.num_actions(), 40);
//! let before = world.scene().objects[0].position;
//! let out = world.step(0).unwrap(); // push object 0 east
//! assert!(world.scene().objects[0].position.x > before.x);
//! assert!(out.displacement[0] > 0.05);
//! ```

use crate::scene::generate::STANDARD_COLORS;
use crate::scene::{Color, Object, Scene, Shape, ShapeSizes};
use hal_physics::{
    standard_push, Backend, BodyShape, BodySpec, Direction, PhysicsError, Push, ResetRegion, TableSpec,
    STANDARD_PUSH_DURATION,
};
use nalgebra::{Point2, Point3, Vector2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt;
use std::str::FromStr;

pub mod compare;

/// Which objects a world holds (paper Appendix D.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Setting {
    /// fixed large rubber spheres of distinct colours
    #[default]
    Standard,
    /// distinct (colour, shape) pairs drawn at every reset
    Diverse,
}

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Setting::Standard => "standard",
            Setting::Diverse => "diverse",
        })
    }
}

impl FromStr for Setting {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "standard" => Ok(Setting::Standard),
            "diverse" => Ok(Setting::Diverse),
            _ => Err(format!("unknown setting `{s}` (expected `standard` or `diverse`)")),
        }
    }
}

/// How actions are numbered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActionSpace {
    /// object × 8 directions ("perfect" pushes of the state-based setting)
    #[default]
    Objects,
    /// 8 directions × 10 × 10 pusher start cells (the image setting)
    Grid,
}

/// One decoded action.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// push object `object` along `direction`, starting 0.15 behind its centre
    Object {
        /// object index
        object: usize,
        /// push direction
        direction: Direction,
    },
    /// start the pusher at grid cell (`i`, `j`) and drive it along `direction`
    Grid {
        /// push direction
        direction: Direction,
        /// x cell, 0..10: x = −0.7 + 0.14·i
        i: usize,
        /// y cell, 0..10: y = −0.35 + 0.12·j
        j: usize,
    },
}

/// Parameters of a world.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldConfig {
    /// which objects
    pub setting: Setting,
    /// number of objects k (standard ≤ 8, diverse ≤ 15)
    pub num_objects: usize,
    /// action numbering
    pub actions: ActionSpace,
    /// shape dimensions (m)
    pub sizes: ShapeSizes,
    /// table walls (m)
    pub table: TableSpec,
    /// reset rule
    pub region: ResetRegion,
}

impl Default for WorldConfig {
    /// The reference standard setting: five spheres, 40 actions.
    fn default() -> Self {
        WorldConfig {
            setting: Setting::Standard,
            num_objects: 5,
            actions: ActionSpace::Objects,
            sizes: ShapeSizes::default(),
            table: TableSpec::default(),
            region: ResetRegion::default(),
        }
    }
}

/// What went wrong in a world.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum WorldError {
    /// a configuration the setting cannot hold
    #[error("{0}")]
    #[diagnostic(code(hal::world::config))]
    Config(String),
    /// an action index outside the action space
    #[error("action {index} is out of range: this world has {count} actions")]
    #[diagnostic(code(hal::world::action))]
    Action {
        /// the index given
        index: usize,
        /// the number of actions
        count: usize,
    },
    /// the physics backend refused
    #[error("physics backend: {0}")]
    #[diagnostic(code(hal::world::physics))]
    Physics(#[from] PhysicsError),
    /// a scene that does not fit this world
    #[error("scene: {0}")]
    #[diagnostic(code(hal::world::scene))]
    Scene(String),
}

/// The result of one push.
#[derive(Debug, Clone, PartialEq)]
pub struct PushOutcome {
    /// the push executed
    pub push: Push,
    /// the object aimed at (object actions only)
    pub object: Option<usize>,
    /// planar distance (m) each object moved
    pub displacement: Vec<f64>,
}

/// A table of objects driven by a physics backend. See the module docs.
pub struct World<B: Backend> {
    backend: B,
    config: WorldConfig,
    scene: Scene,
    bodies: Vec<BodySpec>,
    xy: Vec<Point2<f64>>,
}

impl<B: Backend> fmt::Debug for World<B> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("World")
            .field("backend", &self.backend.name())
            .field("config", &self.config)
            .field("scene", &self.scene)
            .finish_non_exhaustive()
    }
}

/// The `i`-th colour of the standard setting: the five reference colours, then
/// gray, brown and yellow.
fn standard_color(i: usize) -> Color {
    const EXTRA: [Color; 3] = [Color::Gray, Color::Brown, Color::Yellow];
    if i < STANDARD_COLORS.len() {
        STANDARD_COLORS[i]
    } else {
        EXTRA[i - STANDARD_COLORS.len()]
    }
}

/// The physics body of a `shape`.
pub fn body_shape(sizes: &ShapeSizes, shape: Shape) -> BodyShape {
    match shape {
        Shape::Sphere => BodyShape::Sphere { radius: sizes.sphere_radius },
        Shape::Cube => BodyShape::Cube { half_extent: sizes.cube_half_extent },
        Shape::Cylinder => {
            BodyShape::Cylinder { radius: sizes.cylinder_radius, half_height: sizes.cylinder_half_height }
        }
    }
}

/// The name of an object as the unary statements say it, e.g.
/// `large rubber red sphere`.
pub fn object_name(o: &Object) -> String {
    format!("{} {} {} {}", o.size, o.material, o.color, o.shape)
}

impl<B: Backend> World<B> {
    /// A world on `backend`, reset with seed 0.
    pub fn new(backend: B, config: WorldConfig) -> Result<World<B>, WorldError> {
        let max = match config.setting {
            Setting::Standard => 8,
            Setting::Diverse => STANDARD_COLORS.len() * Shape::ALL.len(),
        };
        if config.num_objects == 0 || config.num_objects > max {
            return Err(WorldError::Config(format!(
                "the {} setting holds 1 to {max} objects, not {}",
                config.setting, config.num_objects
            )));
        }
        config.table.validate()?;
        let mut w = World { backend, config, scene: Scene::default(), bodies: Vec::new(), xy: Vec::new() };
        w.reset(0)?;
        Ok(w)
    }

    /// The configuration.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// The backend.
    pub fn backend(&self) -> &B {
        &self.backend
    }

    /// The current scene (attributes and the backend's positions).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Number of actions of the configured action space.
    pub fn num_actions(&self) -> usize {
        match self.config.actions {
            ActionSpace::Objects => 8 * self.scene.len(),
            ActionSpace::Grid => 800,
        }
    }

    /// A new episode: objects (diverse) and positions drawn from a
    /// `ChaCha8Rng` seeded with `seed`.
    pub fn reset(&mut self, seed: u64) -> Result<&Scene, WorldError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.reset_with(&mut rng)
    }

    /// [`Self::reset`] drawing from the caller's generator.
    pub fn reset_with(&mut self, rng: &mut impl Rng) -> Result<&Scene, WorldError> {
        let k = self.config.num_objects;
        let kinds: Vec<(Color, Shape)> = match self.config.setting {
            Setting::Standard => (0..k).map(|i| (standard_color(i), Shape::Sphere)).collect(),
            Setting::Diverse => {
                let mut all: Vec<(Color, Shape)> =
                    STANDARD_COLORS.iter().flat_map(|&c| Shape::ALL.iter().map(move |&s| (c, s))).collect();
                for i in 0..k {
                    let j = rng.random_range(i..all.len());
                    all.swap(i, j);
                }
                all.truncate(k);
                all
            }
        };
        let radii: Vec<f64> = kinds.iter().map(|&(_, s)| self.config.sizes.bounding_radius(s)).collect();
        self.effective_region().sample_into(&radii, || rng.random::<f64>(), &mut self.xy);
        let objects = kinds
            .iter()
            .zip(&self.xy)
            .map(|(&(c, s), p)| Object::large_rubber(c, s, Point3::new(p.x, p.y, self.config.sizes.resting_height(s))))
            .collect();
        self.load(objects)
    }

    /// The reset region actually sampled: the configured one, cut so that
    /// every object lies wholly inside the walls (see the module docs).
    pub fn effective_region(&self) -> ResetRegion {
        let c = self.config.sizes;
        let clearance = [c.sphere_radius, c.cube_half_extent, c.cylinder_radius].into_iter().fold(0.0, f64::max);
        let (r, t) = (self.config.region, self.config.table);
        ResetRegion {
            x: (r.x.0.max(t.x_min + clearance), r.x.1.min(t.x_max - clearance)),
            y: (r.y.0.max(t.y_min + clearance), r.y.1.min(t.y_max - clearance)),
            min_gap: r.min_gap,
        }
    }

    /// Puts exactly these objects (attributes and positions) on the table,
    /// e.g. a scene read from JSON. Positions must rest on the table (centre
    /// height = the shape's resting height) without overlapping.
    pub fn set_scene(&mut self, scene: &Scene) -> Result<&Scene, WorldError> {
        if scene.is_empty() || scene.len() > 15 {
            return Err(WorldError::Scene(format!("a world holds 1 to 15 objects, this scene has {}", scene.len())));
        }
        self.load(scene.objects.clone())
    }

    fn load(&mut self, objects: Vec<Object>) -> Result<&Scene, WorldError> {
        self.bodies = objects
            .iter()
            .map(|o| {
                let mut b = BodySpec::resting(body_shape(&self.config.sizes, o.shape), Point2::new(0.0, 0.0));
                b.position = o.position;
                b
            })
            .collect();
        self.backend.load(&self.config.table, &self.bodies)?;
        self.scene = Scene::new(objects).map_err(|e| WorldError::Scene(e.to_string()))?;
        self.sync();
        Ok(&self.scene)
    }

    fn sync(&mut self) {
        for (o, p) in self.scene.objects.iter_mut().zip(self.backend.positions()) {
            o.position = *p;
        }
    }

    /// Decodes an action index.
    pub fn action(&self, index: usize) -> Result<Action, WorldError> {
        let count = self.num_actions();
        if index >= count {
            return Err(WorldError::Action { index, count });
        }
        let dir = |d: usize| Direction::from_index(d).expect("d < 8");
        Ok(match self.config.actions {
            ActionSpace::Objects => Action::Object { object: index / 8, direction: dir(index % 8) },
            ActionSpace::Grid => Action::Grid { direction: dir(index / 100), i: index / 10 % 10, j: index % 10 },
        })
    }

    /// The push an action stands for in the current scene.
    pub fn push_of(&self, action: Action) -> Push {
        match action {
            Action::Object { object, direction } => standard_push(self.scene.objects[object].position, direction),
            Action::Grid { direction, i, j } => Push {
                start: Point2::new(-0.7 + 0.14 * i as f64, -0.35 + 0.12 * j as f64),
                direction: Vector2::from(direction),
                duration: STANDARD_PUSH_DURATION,
            },
        }
    }

    /// Executes action `index` of the configured action space.
    pub fn step(&mut self, index: usize) -> Result<PushOutcome, WorldError> {
        let action = self.action(index)?;
        self.apply(action)
    }

    /// Executes one decoded action.
    pub fn apply(&mut self, action: Action) -> Result<PushOutcome, WorldError> {
        if let Action::Object { object, .. } = action {
            if object >= self.scene.len() {
                return Err(WorldError::Action { index: object, count: self.scene.len() });
            }
        }
        let push = self.push_of(action);
        let before: Vec<Point3<f64>> = self.backend.positions().to_vec();
        self.backend.push(&push)?;
        self.sync();
        let displacement = before
            .iter()
            .zip(self.backend.positions())
            .map(|(a, b)| ((b.x - a.x).powi(2) + (b.y - a.y).powi(2)).sqrt())
            .collect();
        let object = match action {
            Action::Object { object, .. } => Some(object),
            Action::Grid { .. } => None,
        };
        Ok(PushOutcome { push, object, displacement })
    }

    /// The current centres, to restore later with [`Self::restore`] (used by
    /// planners that try a push and take it back).
    pub fn positions(&self) -> Vec<Point3<f64>> {
        self.backend.positions().to_vec()
    }

    /// Teleports the objects back to `positions`, at rest. A rapier push can
    /// leave a body pressed a millimetre into the table or a few into its
    /// neighbour, which the backends refuse as a position: each body is put
    /// at its shape's resting height, and two bodies that overlap are moved
    /// apart along their line of centres, each by half the overlap, until
    /// they touch.
    pub fn restore(&mut self, positions: &[Point3<f64>]) -> Result<(), WorldError> {
        let mut rest: Vec<Point3<f64>> = if positions.len() == self.bodies.len() {
            positions.iter().zip(&self.bodies).map(|(p, b)| Point3::new(p.x, p.y, b.shape.resting_height())).collect()
        } else {
            positions.to_vec() // the backend names the wrong count
        };
        let mut tries = 0;
        loop {
            match self.backend.set_positions(&rest) {
                Err(PhysicsError::Overlap { a, b, distance, min_distance }) if tries < 64 => {
                    let (pa, pb) = (rest[a], rest[b]);
                    let (dx, dy) = (pb.x - pa.x, pb.y - pa.y);
                    let (ux, uy) = if distance > 1e-12 { (dx / distance, dy / distance) } else { (1.0, 0.0) };
                    let half = 0.5 * (min_distance - distance) + 1e-6;
                    rest[a] = Point3::new(pa.x - ux * half, pa.y - uy * half, pa.z);
                    rest[b] = Point3::new(pb.x + ux * half, pb.y + uy * half, pb.z);
                    tries += 1;
                }
                other => break other?,
            }
        }
        self.sync();
        Ok(())
    }
}
