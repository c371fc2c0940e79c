//! The rapier3d physics backend of `hal` (the default backend).
//!
//! The reference CLEVR-Robot set-up, rebuilt in rapier3d 0.36 (with its
//! `enhanced-determinism` feature, so runs are bit-reproducible):
//! - a fixed table slab whose top face is the plane `z = 0`, and four fixed
//!   walls whose inner faces are at the [`TableSpec`] bounds;
//! - each body a dynamic rigid body (ball, cuboid, or cylinder turned so its
//!   axis is +z) with the spec's mass and friction, rotations locked: bodies
//!   slide rather than roll or tip, which keeps pushes short and scenes calm;
//! - the pusher a heavy (20 kg), weightless dynamic ball of radius 0.05 whose
//!   centre is held at [`RapierConfig::pusher_height`] and whose velocity is
//!   reset to `pusher_speed · d` before every step: it drives bodies like a
//!   kinematic body would, but a body pinned against a wall stops it instead
//!   of being squeezed through the wall. Collision groups let it touch
//!   bodies only, never the table or the walls.
//!
//! A [`Push`] teleports the pusher to `start`, drives it at
//! `pusher_speed · d` for `duration` seconds (rounded to whole steps) of simulated time (fixed step
//! [`RapierConfig::dt`], default 1/60 s), parks it 10 m below the table, then
//! steps at least [`RapierConfig::min_settle_time`] and until every body is slower than [`RapierConfig::rest_speed`] or
//! [`RapierConfig::max_settle_time`] has passed. The defaults are tuned so
//! that a reference push moves its object about 0.2 m (median), like the
//! reference's 0.217 (see `examples/push_distribution.rs`).
//!
//! glam and `f32` stay inside this crate: the boundary speaks nalgebra `f64`.
//! Positions given to `load`/`set_positions` are reported back exactly; a
//! body whose `f32` state a push did not change keeps its exact `f64`
//! position.
//!
//! ```
//! use hal_rapier::RapierBackend;
//! use hal_physics::{standard_push, Backend, BodySpec, Direction, TableSpec};
//! use nalgebra::Point2;
//!
//! let mut b = RapierBackend::default();
//! let ball = BodySpec::standard_sphere(Point2::new(0.0, 0.2));
//! b.load(&TableSpec::default(), &[ball]).unwrap();
//! b.push(&standard_push(ball.position, Direction::E)).unwrap();
//! assert!(b.positions()[0].x > 0.1);
//! ```
#![warn(missing_docs)]

use ::nalgebra::{Point3, Vector3};
use hal_physics::{
    validate_positions, validate_scene, Backend, BodyShape, BodySpec, PhysicsError, Push, PusherSpec, TableSpec,
};
use rapier3d::prelude::*;

/// Parameters of the rapier set-up. Units: metres, seconds, kilograms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RapierConfig {
    /// The pusher.
    pub pusher: PusherSpec,
    /// Height of the pusher's centre above the table (m). Default 0.13, the
    /// centre height of a standard sphere, so contact normals never lift bodies.
    pub pusher_height: f64,
    /// Pusher speed (m/s) per unit length of the push direction: the pusher
    /// moves with velocity `pusher_speed · d`. Default tuned for a median
    /// reference displacement near 0.2 m.
    pub pusher_speed: f64,
    /// Mass of the pusher (kg). Default 20.
    pub pusher_mass: f64,
    /// Simulation time step (s). Default 1/60.
    pub dt: f64,
    /// Settling ends once every body's speed is below this (m/s). Default 0.005.
    pub rest_speed: f64,
    /// Shortest settling phase after the pusher is parked (s), so contacts
    /// squeezed by the pusher can relax. Default 0.1.
    pub min_settle_time: f64,
    /// Longest settling phase after the pusher is parked (s). Default 1.0.
    pub max_settle_time: f64,
    /// Friction coefficient of the table top (combined with each body's by averaging).
    pub table_friction: f64,
    /// Linear damping of bodies (1/s).
    pub linear_damping: f64,
    /// Gravity (m/s², along −z).
    pub gravity: f64,
}

impl Default for RapierConfig {
    fn default() -> Self {
        RapierConfig {
            pusher: PusherSpec::default(),
            pusher_height: 0.13,
            pusher_mass: 20.0,
            pusher_speed: 0.44,
            dt: 1.0 / 60.0,
            rest_speed: 0.005,
            min_settle_time: 0.1,
            max_settle_time: 1.0,
            table_friction: 0.5,
            linear_damping: 0.0,
            gravity: 9.81,
        }
    }
}

const PARK: Vector = Vector::new(0.0, 0.0, -10.0);
const BODIES: Group = Group::GROUP_1;
const STATIC: Group = Group::GROUP_2;
const PUSHER: Group = Group::GROUP_3;

/// The rapier3d backend. See the [crate docs](crate) for the set-up.
pub struct RapierBackend {
    config: RapierConfig,
    world: PhysicsWorld,
    table: TableSpec,
    bodies: Vec<BodySpec>,
    handles: Vec<RigidBodyHandle>,
    pusher: Option<RigidBodyHandle>,
    positions: Vec<Point3<f64>>,
    velocities: Vec<Vector3<f64>>,
    /// The `f32` translation each body had when `positions` was last written.
    last: Vec<Vector>,
}

impl Default for RapierBackend {
    fn default() -> Self {
        Self::new(RapierConfig::default())
    }
}

impl std::fmt::Debug for RapierBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RapierBackend")
            .field("config", &self.config)
            .field("table", &self.table)
            .field("bodies", &self.bodies)
            .field("positions", &self.positions)
            .finish_non_exhaustive()
    }
}

fn to_glam(p: &Point3<f64>) -> Vector {
    Vector::new(p.x as f32, p.y as f32, p.z as f32)
}

fn to_point(v: Vector) -> Point3<f64> {
    Point3::new(v.x as f64, v.y as f64, v.z as f64)
}

impl RapierBackend {
    /// A backend with the given parameters and no bodies.
    pub fn new(config: RapierConfig) -> Self {
        RapierBackend {
            config,
            world: PhysicsWorld::new(),
            table: TableSpec::default(),
            bodies: Vec::new(),
            handles: Vec::new(),
            pusher: None,
            positions: Vec::new(),
            velocities: Vec::new(),
            last: Vec::new(),
        }
    }

    /// The parameters.
    pub fn config(&self) -> &RapierConfig {
        &self.config
    }

    /// The loaded bodies, as given to [`Backend::load`].
    pub fn bodies(&self) -> &[BodySpec] {
        &self.bodies
    }

    fn build_world(&mut self) {
        let c = &self.config;
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -c.gravity as f32);
        world.integration_parameters.dt = c.dt as f32;
        let t = self.table;
        let (cx, cy) = (0.5 * (t.x_min + t.x_max), 0.5 * (t.y_min + t.y_max));
        let (hx, hy) = (0.5 * (t.x_max - t.x_min), 0.5 * (t.y_max - t.y_min));
        let static_groups = InteractionGroups::new(STATIC, BODIES, InteractionTestMode::And);
        let slab = ColliderBuilder::cuboid(hx as f32 + 1.0, hy as f32 + 1.0, 0.5)
            .translation(Vector::new(cx as f32, cy as f32, -0.5))
            .friction(c.table_friction as f32)
            .collision_groups(static_groups);
        world.colliders.insert(slab);
        let (thick, height) = (0.25f32, 0.5f32);
        let walls = [
            (cx - hx - thick as f64, cy, thick, hy as f32 + 2.0 * thick),
            (cx + hx + thick as f64, cy, thick, hy as f32 + 2.0 * thick),
            (cx, cy - hy - thick as f64, hx as f32 + 2.0 * thick, thick),
            (cx, cy + hy + thick as f64, hx as f32 + 2.0 * thick, thick),
        ];
        for (x, y, wx, wy) in walls {
            world.colliders.insert(
                ColliderBuilder::cuboid(wx, wy, height)
                    .translation(Vector::new(x as f32, y as f32, height))
                    .friction(0.0)
                    .collision_groups(static_groups),
            );
        }
        self.handles.clear();
        let body_groups = InteractionGroups::new(BODIES, BODIES | STATIC | PUSHER, InteractionTestMode::And);
        for b in &self.bodies {
            let rb = RigidBodyBuilder::dynamic()
                .translation(to_glam(&b.position))
                .lock_rotations()
                .linear_damping(c.linear_damping as f32);
            let h = world.bodies.insert(rb);
            let collider = match b.shape {
                BodyShape::Sphere { radius } => ColliderBuilder::ball(radius as f32),
                BodyShape::Cube { half_extent } => {
                    let e = half_extent as f32;
                    ColliderBuilder::cuboid(e, e, e)
                }
                BodyShape::Cylinder { radius, half_height } => ColliderBuilder::cylinder(
                    half_height as f32,
                    radius as f32,
                )
                .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0)),
            }
            .mass(b.mass as f32)
            .friction(b.friction as f32)
            .restitution(0.0)
            .collision_groups(body_groups);
            world.colliders.insert_with_parent(collider, h, &mut world.bodies);
            self.handles.push(h);
        }
        let pusher = world.bodies.insert(
            RigidBodyBuilder::dynamic()
                .translation(PARK)
                .gravity_scale(0.0)
                .locked_axes(LockedAxes::ROTATION_LOCKED | LockedAxes::TRANSLATION_LOCKED_Z)
                .can_sleep(false),
        );
        world.colliders.insert_with_parent(
            ColliderBuilder::ball(c.pusher.radius as f32)
                .mass(c.pusher_mass as f32)
                .friction(0.0)
                .restitution(0.0)
                .collision_groups(InteractionGroups::new(PUSHER, BODIES, InteractionTestMode::And)),
            pusher,
            &mut world.bodies,
        );
        self.pusher = Some(pusher);
        self.world = world;
    }

    /// Copies the rapier state into the `f64` caches; a body whose `f32`
    /// translation did not change keeps its exact position.
    fn read_back(&mut self) {
        for (i, h) in self.handles.iter().enumerate() {
            let rb = &self.world.bodies[*h];
            let t = rb.translation();
            if t != self.last[i] {
                self.positions[i] = to_point(t);
                self.last[i] = t;
            }
            let v = rb.linvel();
            self.velocities[i] = Vector3::new(v.x as f64, v.y as f64, v.z as f64);
        }
    }

    fn at_rest(&self) -> bool {
        let limit = self.config.rest_speed as f32;
        self.handles.iter().all(|h| self.world.bodies[*h].linvel().length() < limit)
    }
}

impl Backend for RapierBackend {
    fn name(&self) -> &'static str {
        "rapier"
    }

    fn load(&mut self, table: &TableSpec, bodies: &[BodySpec]) -> Result<(), PhysicsError> {
        validate_scene(table, bodies)?;
        self.table = *table;
        self.bodies.clear();
        self.bodies.extend_from_slice(bodies);
        self.build_world();
        self.positions.clear();
        self.positions.extend(bodies.iter().map(|b| b.position));
        self.last.clear();
        self.last.extend(bodies.iter().map(|b| to_glam(&b.position)));
        self.velocities.clear();
        self.velocities.resize(bodies.len(), Vector3::zeros());
        Ok(())
    }

    fn set_positions(&mut self, positions: &[Point3<f64>]) -> Result<(), PhysicsError> {
        validate_positions(&self.table, &self.bodies, positions.iter().copied())?;
        for (i, (h, p)) in self.handles.iter().zip(positions).enumerate() {
            let rb = &mut self.world.bodies[*h];
            let t = to_glam(p);
            rb.set_position(Pose::from_translation(t), true);
            rb.set_linvel(Vector::ZERO, true);
            rb.set_angvel(Vector::ZERO, true);
            self.last[i] = t;
        }
        if let Some(p) = self.pusher {
            self.world.bodies[p].set_translation(PARK, false);
        }
        self.positions.copy_from_slice(positions);
        self.velocities.fill(Vector3::zeros());
        Ok(())
    }

    fn push(&mut self, push: &Push) -> Result<(), PhysicsError> {
        push.validate()?;
        let Some(pusher) = self.pusher else {
            return Ok(());
        };
        if push.duration <= 0.0 {
            return Ok(());
        }
        let c = self.config;
        let start = Vector3::new(push.start.x, push.start.y, c.pusher_height);
        let vel = c.pusher_speed * Vector3::new(push.direction.x, push.direction.y, 0.0);
        let at = |t: f64| {
            let p = start + vel * t;
            Vector::new(p.x as f32, p.y as f32, p.z as f32)
        };

        let v = Vector::new(vel.x as f32, vel.y as f32, 0.0);
        let rb = &mut self.world.bodies[pusher];
        rb.set_translation(at(0.0), true);
        let steps = (push.duration / c.dt).round().max(1.0) as usize;
        for _ in 0..steps {
            self.world.bodies[pusher].set_linvel(v, true);
            self.world.step();
        }
        let rb = &mut self.world.bodies[pusher];
        rb.set_translation(PARK, false);
        rb.set_linvel(Vector::ZERO, false);
        let settle = (c.max_settle_time / c.dt).ceil() as usize;
        let min_settle = (c.min_settle_time / c.dt).ceil() as usize;
        for i in 0..settle.max(min_settle) {
            if i >= min_settle && self.at_rest() {
                break;
            }
            self.world.step();
        }
        self.read_back();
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
