//! An analytic push model for `hal`: fast, exact and deterministic.
//!
//! Every body is a disc in the table plane (radius
//! [`BodyShape::bounding_radius`](hal_physics::BodyShape::bounding_radius) for
//! contacts, [`wall_clearance`](hal_physics::BodyShape::wall_clearance) for
//! walls); heights never change and masses are equal. Velocities are reported
//! as zero: every push ends at rest.
//!
//! Two models of one [`Push`] with direction `d` and duration `T` (unit
//! `u = d/|d|`), chosen by [`KinematicConfig::model`]:
//!
//! **[`PushModel::Drive`] (the default): a driven pusher, then a coast.**
//! 1. *Drive.* The pusher disc (radius 0.05) moves from `start` along `u` for
//!    `pusher_speed · |d| · T` metres in substeps of at most
//!    [`KinematicConfig::substep`]. After every substep the overlaps are
//!    relaxed, quasi-statically and without friction. The pusher is
//!    immovable: a body overlapping it is moved out along the line of centres
//!    and becomes *driven*: it keeps the pusher's course (the heavy pusher
//!    holds it). A driven body that overlaps another pushes it with Coulomb
//!    friction ([`KinematicConfig::friction`], 0.5): while the contact sticks
//!    the other body is carried along the same course, otherwise it moves
//!    along the edge of the friction cone, and it is driven in turn. So the
//!    pusher keeps driving its object, the object drives whatever it meets,
//!    and a glancing contact sends the other body off at an angle. (With
//!    friction 0 the solve is frictionless instead: the driven body pushes
//!    along the line of centres and itself slides sideways along its driver's
//!    surface, the least motion of two equal masses, in closed form.) Bodies
//!    outside such a chain move apart half each, every body stays inside the
//!    walls, and what a wall keeps one body from taking the other gives way.
//!    A body pinned against a wall stops the pusher.
//! 2. *Coast.* Each body leaves the drive with the velocity of its last
//!    substep and slides `coast · v²` further along it (table friction), front
//!    bodies first; a coasting body that meets another stops and hands it the
//!    rest of its travel times `cos θ` (θ the angle between the motion and the
//!    line of centres), and walls stop it.
//!
//! The defaults are the rapier backend's pusher speed (0.44 m/s) and a coast
//! fitted so that a lone sphere moves as far as on rapier (0.221 m for a
//! cardinal reference push, which starts the pusher 0.03 inside the sphere;
//! 0.229 against 0.231 diagonally). Over random mid-episode pushes the drive
//! model makes exactly rapier's newly true statements after about 82 % of
//! pushes, the transfer model after 72 % (`hal physics` prints the figures).
//!
//! **[`PushModel::Transfer`] (this crate's first model, kept so that older
//! figures can be reproduced): a sweep and a hand-over.** The pusher
//! sweeps `D = pusher_speed · |d| · T` (speed 0.55: 0.22 m); the first body it
//! touches at sweep distance `t` slides `D − t`; a sliding body stops at the
//! first wall (the remaining travel is lost) or at contact with another body,
//! which then slides the remaining travel times `cos θ` along the line of
//! centres, for up to [`KinematicConfig::max_transfers`] contacts. The pushed
//! object stops dead at its first contact, which makes pushes through a crowd
//! much shorter than the reference's (median displacement 0.180 against
//! 0.217, p10 0.041).
//!
//! All arithmetic is plain `f64` in a fixed order with no randomness, so
//! results are bit-reproducible; a push on five bodies takes a few
//! microseconds (drive) or well under one (transfer).
//!
//! Why a hand-written model next to rapier: it is two orders of magnitude
//! faster, has no `f32` round-off, and its behaviour can be read off this
//! page. The drive model follows rapier's set-up (a heavy pusher driven at
//! constant velocity that a pinned body stops, bodies that slide rather than
//! roll, equal masses) but ignores friction between bodies and momentum, so
//! it stays a stand-in: figures that matter are also measured on rapier.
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
//! // the pusher's 0.03 start overlap, 0.44 m/s for 0.4 s, then a coast of 0.08 · 0.44²
//! let x = b.positions()[0].x;
//! assert!((x - (0.03 + 0.176 + 0.08 * 0.44 * 0.44)).abs() < 1e-9, "{x}");
//! assert_eq!(b.positions()[0].y, 0.2);
//! ```
#![warn(missing_docs)]

use hal_physics::{validate_positions, validate_scene, Backend, BodySpec, PhysicsError, Push, PusherSpec, TableSpec};
use nalgebra::{Point3, Vector2, Vector3};

/// Which push model a [`KinematicBackend`] runs (see the [crate docs](crate)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PushModel {
    /// A driven pusher with quasi-static contact relaxation, then a coast.
    #[default]
    Drive,
    /// A sweep whose first body stops at its first contact and hands its travel on.
    Transfer,
}

/// Parameters of the kinematic push model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicConfig {
    /// The push model.
    pub model: PushModel,
    /// The pusher.
    pub pusher: PusherSpec,
    /// Pusher speed (m/s) per unit length of the push direction; the pusher
    /// travels `pusher_speed · |d| · duration`. Default 0.44 (the rapier
    /// backend's) for [`PushModel::Drive`]; [`KinematicConfig::transfer`] uses 0.55.
    pub pusher_speed: f64,
    /// Coulomb friction coefficient of the contacts a driven body makes with
    /// the bodies it pushes (drive model). Default 0.5, the rapier backend's
    /// body friction. With friction a driven body moves with its driver (as
    /// rapier's heavy pusher holds its ball) and drags the bodies it meets
    /// along while the contact sticks; 0 gives the frictionless solve, in
    /// which a driven body slides sideways along its driver.
    pub friction: f64,
    /// Coasting distance per squared speed (m per (m/s)²), `1 / (2 μ g)` for
    /// a sliding friction coefficient μ (drive model). Default 0.08.
    pub coast: f64,
    /// Longest pusher substep of the drive (m). Default 0.02.
    pub substep: f64,
    /// Most relaxation passes per substep (drive model). Default 8.
    pub relax_iterations: usize,
    /// Most body–body hand-overs followed in one slide (chain length bound). Default 16.
    pub max_transfers: usize,
}

impl Default for KinematicConfig {
    fn default() -> Self {
        KinematicConfig {
            model: PushModel::Drive,
            pusher: PusherSpec::default(),
            pusher_speed: 0.44,
            friction: 0.5,
            coast: 0.08,
            substep: 0.02,
            relax_iterations: 8,
            max_transfers: 16,
        }
    }
}

impl KinematicConfig {
    /// The transfer model with its original parameters (speed 0.55: a reference push sweeps 0.22 m).
    pub fn transfer() -> Self {
        KinematicConfig { model: PushModel::Transfer, pusher_speed: 0.55, ..Default::default() }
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
    /// Scratch of the drive: planar positions at the start of the last substep.
    before: Vec<Vector2<f64>>,
    /// Scratch of the drive: coasting order.
    order: Vec<usize>,
    /// Scratch of the drive: how often each body has moved during this push.
    moves: Vec<u32>,
    /// Scratch of the drive: per body pair (upper triangle, row-major), the
    /// two bodies' `moves` when the pair was last found apart (a pair neither
    /// of whose bodies has moved since cannot overlap, so it is not checked).
    apart: Vec<(u32, u32)>,
    /// Scratch of a substep: each body's place in the chain of contacts from
    /// the pusher (0: touched by the pusher; `u32::MAX`: not driven).
    rank: Vec<u32>,
    /// Scratch of a substep: for each driven body, the unit direction it is
    /// driven in (with friction) or the contact normal from its driver (without).
    drive_dir: Vec<Vector2<f64>>,
}

/// Below this length, motion is ignored (m).
const EPS: f64 = 1e-12;
/// Overlaps below this are considered resolved (m).
const OVERLAP_TOLERANCE: f64 = 1e-9;
/// Most passes over the body pairs alone after the pusher's relaxation passes.
const SEPARATION_PASSES: usize = 32;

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

    /// Puts body `i` at planar `q`, kept inside the walls; returns where it went.
    #[inline]
    fn place(&mut self, i: usize, q: Vector2<f64>) -> Vector2<f64> {
        let t = &self.table;
        let c = self.clearance[i];
        let pos = &mut self.positions[i];
        pos.x = q.x.clamp(t.x_min + c, t.x_max - c);
        pos.y = q.y.clamp(t.y_min + c, t.y_max - c);
        Vector2::new(pos.x, pos.y)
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

    /// Slides body `i` along unit `v` by up to `travel`, handing on to hit bodies.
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
            // The clamp guards against rounding; a body that started across a wall is pulled inside.
            self.place(i, p + v * limit);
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

    /// The transfer model of one push (see the crate docs).
    fn push_transfer(&mut self, start: Vector2<f64>, u: Vector2<f64>, sweep: f64) {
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
    }

    /// Moves body `i` by `delta` (kept inside the walls); returns the motion achieved.
    #[inline]
    fn shift(&mut self, i: usize, delta: Vector2<f64>) -> Vector2<f64> {
        let p = self.xy(i);
        let q = self.place(i, p + delta);
        if q != p {
            self.moves[i] += 1;
        }
        q - p
    }

    /// How far discs of combined radius `reach` whose centres differ by `d`
    /// overlap, if by more than the tolerance (the square root is taken only then).
    #[inline]
    fn overlap(d: Vector2<f64>, reach: f64) -> Option<(f64, f64)> {
        let d2 = d.norm_squared();
        if d2 >= reach * reach {
            return None;
        }
        let dist = d2.sqrt();
        let overlap = reach - dist;
        (overlap > OVERLAP_TOLERANCE).then_some((overlap, dist))
    }

    /// Relaxes every overlap with the pusher disc at `pusher`; returns the
    /// largest overlap left between the pusher and a body ahead of it (along `u`).
    ///
    /// Gauss–Seidel passes over the pusher contacts and the body pairs until
    /// nothing overlaps (at most [`KinematicConfig::relax_iterations`]). The
    /// pusher is immovable. A body it touches is *driven* and pushes the bodies
    /// it meets ([`Self::drive_contact`]: with friction or without), which are
    /// driven in turn, down the chain; two bodies outside a chain move apart
    /// half each. When walls keep that from converging, further passes over the
    /// pairs alone separate the bodies (giving way to the pusher instead).
    fn relax(&mut self, pusher: Vector2<f64>, u: Vector2<f64>) -> f64 {
        let n = self.positions.len();
        let rp = self.config.pusher.radius;
        self.rank.clear();
        self.rank.resize(n, u32::MAX);
        self.drive_dir.clear();
        self.drive_dir.resize(n, Vector2::zeros());
        let mut converged = false;
        for _ in 0..self.config.relax_iterations {
            let mut worst = 0.0f64;
            // bodies the pusher moved in this pass (bit j)
            let mut pushed = 0u64;
            for j in 0..n {
                let d = self.xy(j) - pusher;
                if let Some((overlap, dist)) = Self::overlap(d, rp + self.radius[j]) {
                    let normal = if dist > EPS { d / dist } else { u };
                    self.shift(j, normal * overlap);
                    self.rank[j] = 0;
                    self.drive_dir[j] = if self.config.friction > 0.0 { u } else { normal };
                    worst = worst.max(overlap);
                    pushed |= 1 << (j % 64);
                }
            }
            let pairs = self.separate_pairs(u, true);
            worst = worst.max(pairs);
            if worst <= OVERLAP_TOLERANCE {
                converged = true;
                break;
            }
            // The next pass would be a no-op when no pair overlapped and every
            // body the pusher moved is now clear of it (the others have not
            // moved since they were found clear): it would find nothing and
            // end the relaxation, so end it here. Exact: the same tests on
            // the same positions. (Up to 64 bodies; more take the next pass.)
            if pairs <= OVERLAP_TOLERANCE
                && n <= 64
                && (0..n).all(|j| {
                    pushed & (1 << j) == 0 || Self::overlap(self.xy(j) - pusher, rp + self.radius[j]).is_none()
                })
            {
                converged = true;
                break;
            }
        }
        if converged {
            // The last pass moved nothing and found no overlap with the pusher.
            return 0.0;
        }
        for _ in 0..SEPARATION_PASSES {
            if self.separate_pairs(u, false) <= OVERLAP_TOLERANCE {
                break;
            }
        }
        (0..n)
            .filter(|&j| (self.xy(j) - pusher).dot(&u) > 0.0)
            .filter_map(|j| Self::overlap(self.xy(j) - pusher, rp + self.radius[j]))
            .fold(0.0, |worst, (overlap, _)| worst.max(overlap))
    }

    /// One pass over the body pairs, moving overlapping ones apart (along
    /// their chains from the pusher when `chains`, else half each); returns the
    /// largest overlap met.
    fn separate_pairs(&mut self, u: Vector2<f64>, chains: bool) -> f64 {
        let n = self.positions.len();
        let mut worst = 0.0f64;
        let mut pair = 0;
        for i in 0..n {
            for j in i + 1..n {
                let (k, seen) = (pair, (self.moves[i], self.moves[j]));
                pair += 1;
                if self.apart[k] == seen {
                    continue;
                }
                let d = self.xy(j) - self.xy(i);
                let Some((overlap, dist)) = Self::overlap(d, self.radius[i] + self.radius[j]) else {
                    self.apart[k] = seen;
                    continue;
                };
                let normal = if dist > EPS { d / dist } else { u };
                let (ri, rj) = (self.rank[i], self.rank[j]);
                if chains && ri < rj {
                    self.drive_contact(i, j, normal, overlap);
                } else if chains && rj < ri {
                    self.drive_contact(j, i, -normal, overlap);
                } else {
                    // Half each; what a wall keeps one from taking goes to the other.
                    let by_j = self.shift(j, normal * (0.5 * overlap)).dot(&normal);
                    let by_i = -self.shift(i, -normal * (overlap - by_j)).dot(&normal);
                    let rest = overlap - by_j - by_i;
                    if rest > OVERLAP_TOLERANCE {
                        self.shift(j, normal * rest);
                    }
                }
                worst = worst.max(overlap);
            }
        }
        worst
    }

    /// Resolves an `overlap` between driven body `a` and body `b` (unit
    /// `normal` from `a` to `b`); whatever a wall keeps `b` from taking, `a`
    /// gives way.
    ///
    /// With friction μ, `a` stays on its course `v` (its driver holds it) and
    /// `b` moves so that the contact just closes: along `v` itself while the
    /// contact sticks (the angle between `v` and the normal within the
    /// friction cone, `|v − (v·n)n| ≤ μ·(v·n)`), else along the cone's edge
    /// `n + μ·t̂` (t̂ the tangential part of `v`), the direction of the contact
    /// force, as a quasi-static body with isotropic table friction moves.
    ///
    /// Without friction `a` may only slide along the tangent `t` of its
    /// driver's contact, so the least motion (equal masses) that removes the
    /// overlap is `b` by `o / (1 + τ²)` along the normal and `a` by
    /// `o·τ / (1 + τ²)` along `−t`, with `τ = t·normal`.
    fn drive_contact(&mut self, a: usize, b: usize, normal: Vector2<f64>, overlap: f64) {
        let mu = self.config.friction;
        let (by_a, step) = if mu > 0.0 {
            let v = self.drive_dir[a];
            let vn = v.dot(&normal);
            let tangential = v - normal * vn;
            let t = tangential.norm();
            let step = if vn > EPS && t <= mu * vn {
                v * (overlap / vn)
            } else if t > EPS {
                (normal + tangential * (mu / t)) * overlap
            } else {
                normal * overlap
            };
            (0.0, self.shift(b, step))
        } else {
            let c = self.drive_dir[a];
            let t = Vector2::new(-c.y, c.x);
            let tau = t.dot(&normal);
            let k = overlap / (1.0 + tau * tau);
            let step = self.shift(b, normal * k);
            (-self.shift(a, -t * (k * tau)).dot(&normal), step)
        };
        let rest = overlap - step.dot(&normal) - by_a;
        if rest > OVERLAP_TOLERANCE {
            self.shift(a, -normal * rest);
        }
        if self.rank[a] + 1 < self.rank[b] {
            self.rank[b] = self.rank[a] + 1;
            self.drive_dir[b] = if mu > 0.0 {
                let l = step.norm();
                if l > EPS {
                    step / l
                } else {
                    normal
                }
            } else {
                normal
            };
        }
    }

    /// The drive model of one push (see the crate docs).
    fn push_drive(&mut self, start: Vector2<f64>, u: Vector2<f64>, distance: f64, duration: f64) {
        let steps = (distance / self.config.substep).ceil().max(1.0) as usize;
        let h = distance / steps as f64;
        let dt = duration / steps as f64;
        let n = self.positions.len();
        let mut before = std::mem::take(&mut self.before);
        self.moves.clear();
        self.moves.resize(n, 0);
        self.apart.clear();
        self.apart.resize(n * n.saturating_sub(1) / 2, (u32::MAX, u32::MAX));
        let mut pusher = start;
        for _ in 0..steps {
            before.clear();
            before.extend((0..n).map(|i| self.xy(i)));
            pusher += u * h;
            let blocked = self.relax(pusher, u);
            // A body held by a wall keeps the pusher from advancing further.
            if blocked > 0.5 * h {
                break;
            }
        }
        if self.config.coast > 0.0 {
            // The bodies that moved in the last substep coast, front bodies
            // first, so a train of bodies coasts together.
            let mut order = std::mem::take(&mut self.order);
            order.clear();
            order.extend((0..n).filter(|&i| (self.xy(i) - before[i]).norm() > EPS));
            let speed = |s: &Self, i: usize| (s.xy(i) - before[i]) / dt;
            order.sort_by(|&a, &b| {
                let (va, vb) = (speed(self, a), speed(self, b));
                let fa = self.xy(a).dot(&va.normalize());
                let fb = self.xy(b).dot(&vb.normalize());
                fb.total_cmp(&fa).then(a.cmp(&b))
            });
            for &i in &order {
                let v = speed(self, i);
                let s = v.norm();
                self.slide(i, v / s, self.config.coast * s * s);
            }
            self.order = order;
        }
        self.before = before;
    }
}

impl Backend for KinematicBackend {
    fn name(&self) -> &'static str {
        match self.config.model {
            PushModel::Drive if self.config.friction > 0.0 => "kinematic",
            PushModel::Drive => "kinematic-frictionless",
            PushModel::Transfer => "kinematic-transfer",
        }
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
        let distance = self.config.pusher_speed * len * push.duration;
        let start = push.start.coords;
        match self.config.model {
            PushModel::Drive => self.push_drive(start, u, distance, push.duration),
            PushModel::Transfer => self.push_transfer(start, u, distance),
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
