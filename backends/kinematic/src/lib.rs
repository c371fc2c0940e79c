//! An analytic push model for `hal`: fast, exact and deterministic.
//!
//! Every body is a disc in the table plane (radius
//! [`BodyShape::bounding_radius`](hal_physics::BodyShape::bounding_radius) for
//! contacts, [`wall_clearance`](hal_physics::BodyShape::wall_clearance) for
//! walls); heights never change. Mass and friction are ignored. A push is
//! quasi-static, so every velocity is always zero.
//!
//! The model of one [`Push`] with direction `d` and duration `T`:
//! 1. The pusher disc (radius 0.05) sweeps from `start` along `u = d/|d|` for
//!    `D = pusher_speed · |d| · T` metres. With the default
//!    [`KinematicConfig::pusher_speed`] of 0.55 m/s a reference push (0.4 s)
//!    sweeps 0.22 m along E/N/W/S (the reference's median displacement is
//!    0.217, the rapier backend's free push 0.22–0.23) and 0.249 m along the
//!    diagonals, whose vectors have length 1.131. Because a blocked body
//!    hands its travel on (step 3), the pushed object's own median
//!    displacement over random reference scenes is lower (about 0.18).
//! 2. The first body the swept disc touches while approaching it (a body the
//!    pusher already overlaps at the start counts, if the pusher moves towards
//!    its centre) is hit at sweep distance `t` and slides `D − t` along `u`.
//!    The reference push starts 0.15·d behind the object's centre, inside the
//!    contact distance, so it moves its object the full `D`.
//! 3. A sliding body stops at the first wall it reaches (remaining travel is
//!    lost), or at contact with another body: then the hit body slides the
//!    remaining travel times `cos θ` along the line of centres (θ = angle
//!    between the motion and that line; head-on hits transfer everything,
//!    the tangential part is dropped). Chains are followed up to
//!    [`KinematicConfig::max_transfers`] contacts.
//!
//! All arithmetic is plain `f64` with no randomness, so results are
//! bit-reproducible; a push on five bodies takes well under a microsecond.
//!
//! ```
//! use hal_kinematic::KinematicBackend;
//! use hal_physics::{standard_push, Backend, BodySpec, Direction, TableSpec};
//! use nalgebra::Point2;
//!
//! let mut b = KinematicBackend::default();
//! let ball = BodySpec::standard_sphere(Point2::new(0.0, 0.2));
//! b.load(&TableSpec::default(), &[ball]).unwrap();
//! b.push(&standard_push(ball.position, Direction::E)).unwrap();
//! assert!((b.positions()[0].x - 0.22).abs() < 1e-12);
//! ```
#![warn(missing_docs)]

use hal_physics::{validate_positions, validate_scene, Backend, BodySpec, PhysicsError, Push, PusherSpec, TableSpec};
use nalgebra::{Point3, Vector2, Vector3};

/// Parameters of the kinematic push model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicConfig {
    /// The pusher.
    pub pusher: PusherSpec,
    /// Pusher speed (m/s) per unit length of the push direction vector; the
    /// sweep length is `pusher_speed · |d| · duration`. Default 0.55, so a
    /// reference push sweeps 0.22 m.
    pub pusher_speed: f64,
    /// Most body–body contacts followed in one push (chain length bound). Default 16.
    pub max_transfers: usize,
}

impl Default for KinematicConfig {
    fn default() -> Self {
        KinematicConfig { pusher: PusherSpec::default(), pusher_speed: 0.55, max_transfers: 16 }
    }
}

/// The kinematic backend. See the [crate docs](crate) for the model.
#[derive(Debug, Clone, Default)]
pub struct KinematicBackend {
    config: KinematicConfig,
    table: TableSpec,
    bodies: Vec<BodySpec>,
    /// Contact radius per body.
    radius: Vec<f64>,
    /// Wall clearance per body.
    clearance: Vec<f64>,
    positions: Vec<Point3<f64>>,
    velocities: Vec<Vector3<f64>>,
}

/// Below this sweep length, motion is ignored (m).
const EPS: f64 = 1e-12;

/// Entry distance along unit `u` at which a disc starting at `from` first
/// touches a disc of combined radius `reach` centred at `c`, if it is
/// approaching `c` and the entry is within `max`. Starting inside counts as 0.
#[inline]
fn sweep_hit(from: Vector2<f64>, u: Vector2<f64>, c: Vector2<f64>, reach: f64, max: f64) -> Option<f64> {
    let w = c - from;
    let b = w.dot(&u);
    if b <= 0.0 {
        return None;
    }
    let q = w.norm_squared() - reach * reach;
    let disc = b * b - q;
    if disc < 0.0 {
        return None;
    }
    let t = (b - disc.sqrt()).max(0.0);
    (t <= max).then_some(t)
}

impl KinematicBackend {
    /// A backend with the given parameters and no bodies.
    pub fn new(config: KinematicConfig) -> Self {
        KinematicBackend { config, ..Default::default() }
    }

    /// The parameters.
    pub fn config(&self) -> &KinematicConfig {
        &self.config
    }

    /// The loaded bodies, as given to [`Backend::load`].
    pub fn bodies(&self) -> &[BodySpec] {
        &self.bodies
    }

    #[inline]
    fn xy(&self, i: usize) -> Vector2<f64> {
        Vector2::new(self.positions[i].x, self.positions[i].y)
    }

    /// Distance body `i` may travel along unit `v` before its footprint meets a wall.
    #[inline]
    fn wall_limit(&self, i: usize, v: Vector2<f64>) -> f64 {
        let p = self.xy(i);
        let c = self.clearance[i];
        let t = &self.table;
        let mut limit = f64::INFINITY;
        if v.x > 0.0 {
            limit = limit.min((t.x_max - c - p.x) / v.x);
        } else if v.x < 0.0 {
            limit = limit.min((t.x_min + c - p.x) / v.x);
        }
        if v.y > 0.0 {
            limit = limit.min((t.y_max - c - p.y) / v.y);
        } else if v.y < 0.0 {
            limit = limit.min((t.y_min + c - p.y) / v.y);
        }
        limit.max(0.0)
    }

    /// Slides body `i` along unit `v` by up to `travel`, transferring to hit bodies.
    fn slide(&mut self, mut i: usize, mut v: Vector2<f64>, mut travel: f64) {
        for _ in 0..=self.config.max_transfers {
            if travel <= EPS {
                return;
            }
            let p = self.xy(i);
            let wall = self.wall_limit(i, v);
            let mut limit = travel.min(wall);
            let mut hit = None;
            for j in 0..self.positions.len() {
                if j == i {
                    continue;
                }
                let reach = self.radius[i] + self.radius[j];
                if let Some(t) = sweep_hit(p, v, self.xy(j), reach, limit) {
                    if hit.is_none() || t < limit {
                        limit = t;
                        hit = Some(j);
                    }
                }
            }
            let q = p + v * limit;
            let t = &self.table;
            let c = self.clearance[i];
            // Clamp against rounding; a body that started across a wall is pulled inside.
            let pos = &mut self.positions[i];
            pos.x = q.x.clamp(t.x_min + c, t.x_max - c);
            pos.y = q.y.clamp(t.y_min + c, t.y_max - c);
            match hit {
                Some(j) => {
                    let n = self.xy(j) - self.xy(i);
                    let len = n.norm();
                    if len <= EPS {
                        return;
                    }
                    let n = n / len;
                    travel = (travel - limit) * v.dot(&n).max(0.0);
                    v = n;
                    i = j;
                }
                None => return,
            }
        }
    }
}

impl Backend for KinematicBackend {
    fn name(&self) -> &'static str {
        "kinematic"
    }

    fn load(&mut self, table: &TableSpec, bodies: &[BodySpec]) -> Result<(), PhysicsError> {
        validate_scene(table, bodies)?;
        self.table = *table;
        self.bodies.clear();
        self.bodies.extend_from_slice(bodies);
        self.radius.clear();
        self.radius.extend(bodies.iter().map(|b| b.shape.bounding_radius()));
        self.clearance.clear();
        self.clearance.extend(bodies.iter().map(|b| b.shape.wall_clearance()));
        self.positions.clear();
        self.positions.extend(bodies.iter().map(|b| b.position));
        self.velocities.clear();
        self.velocities.resize(bodies.len(), Vector3::zeros());
        Ok(())
    }

    fn set_positions(&mut self, positions: &[Point3<f64>]) -> Result<(), PhysicsError> {
        validate_positions(&self.table, &self.bodies, positions.iter().copied())?;
        self.positions.copy_from_slice(positions);
        Ok(())
    }

    fn push(&mut self, push: &Push) -> Result<(), PhysicsError> {
        push.validate()?;
        let len = push.direction.norm();
        if len <= EPS || push.duration <= 0.0 {
            return Ok(());
        }
        let u = push.direction / len;
        let sweep = self.config.pusher_speed * len * push.duration;
        let start = push.start.coords;
        let mut first: Option<(usize, f64)> = None;
        for j in 0..self.positions.len() {
            let reach = self.config.pusher.radius + self.radius[j];
            let max = first.map_or(sweep, |(_, t)| t);
            if let Some(t) = sweep_hit(start, u, self.xy(j), reach, max) {
                if first.is_none_or(|(_, best)| t < best) {
                    first = Some((j, t));
                }
            }
        }
        if let Some((k, t)) = first {
            self.slide(k, u, sweep - t);
        }
        Ok(())
    }

    fn positions(&self) -> &[Point3<f64>] {
        &self.positions
    }

    fn velocities(&self) -> &[Vector3<f64>] {
        &self.velocities
    }

    fn num_bodies(&self) -> usize {
        self.positions.len()
    }
}
