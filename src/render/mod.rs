//! A deterministic software renderer for the 64×64 image observations of the
//! image setting (paper §5.1 and Appendix D "image-based observation"; docs/design.md
//! §3 "Observations"), and the PNG encoding behind `hal render`.
//!
//! # What it matches
//!
//! The reference renders its MuJoCo scene with a free camera (azimuth 90°,
//! elevation −45°, distance 2.37, look-at (−0.12, 0.22, −0.235), MuJoCo's
//! default fovy 45°) at 300 × 300 and resizes to 64 × 64. We reproduce that
//! scene in our frame, where the table surface is z = 0:
//!
//! * **Height offset.** Fitting the table's silhouette in
//!   `docs/reference/clevr_robot_view_300.png` fixes the table up to a scale about
//!   the camera centre (a larger, lower plane projects identically); the
//!   spheres' apparent diameters (46, 43, 40, 42, 36 px for radius 0.13) pin
//!   the scale, and put the table surface at MuJoCo z ≈ −0.30…−0.33 with a
//!   visible plane of x ∈ [−1, 1], y ∈ [−0.5, 1.5]. That is exactly the
//!   CLEVR-Robot scene file: a plane at `pos='0 0.5 -0.325' size='1 1'`, objects
//!   at z = −0.325 + radius. So MuJoCo z = our z − 0.325, the look-at point is
//!   our (−0.12, 0.22, 0.09), and the grey plane is drawn over
//!   x ∈ [−1, 1], y ∈ [−0.5, 1.5] ([`Table::default`]); the walls at
//!   x = ±0.6, y = −0.3 / 0.7 are invisible, as in the reference. The camera
//!   sits on the −y side looking towards +y, so +x is image-right and +y is
//!   the far side (top of the image).
//! * **Lights.** MuJoCo's headlight (ambient 0.1, diffuse 0.4, directional
//!   along the camera's forward axis, no shadows) plus the scene's light: a
//!   spotlight at MuJoCo (0, 0, 3) pointing down, diffuse 0.5, MuJoCo's
//!   default cutoff 45° and exponent 10, casting shadows ([`Lighting`]). With
//!   the table's default grey 0.5 and MuJoCo's default material (specular 0.5,
//!   shininess 0.5 → Phong exponent 64) this model reproduces the reference
//!   table's brightness gradient to within 1–2 levels of 255 along the
//!   image's centre column (73 at the far edge … 113 near the middle), its
//!   shadow level (49 = 0.5 · (0.1 + 0.4 · cos 45°)) and, through the
//!   specular term, the brighter strip at the near edge.
//! * **Colours.** The CLEVR-Robot RGBA values (red 1 0.1 0.1, blue 0.2 0.5 1,
//!   green 0.2 1 0, purple 0.8 0.2 1, cyan 0.2 1 1) and CLEVR v1.0's values for
//!   the colours CLEVR-Robot does not use (gray, brown, yellow), see
//!   [`albedo`]; rubber has no specular term, metal has MuJoCo's CLEVR-Robot
//!   metal material (specular 1, shininess 1 → 128, emission 0.2). The pusher
//!   is a white sphere of radius 0.05.
//! * **Shadows.** Soft, analytic: a table point's shadow ray towards the spot
//!   is tested against each object's silhouette with a smooth step of
//!   ±[`Lighting::penumbra`] metres around its edge (exact distance to a
//!   sphere; for cubes and cylinders the footprint at mid-height, which is
//!   what a near-vertical light sees). Objects shadow the table, not each
//!   other: the reset rule keeps them 0.1 apart and the light is nearly
//!   overhead, so object-on-object shadows do not occur in these scenes.
//!
//! Rendered at 300 × 300 with the five sphere positions fitted to that
//! picture, the result differs from `clevr_robot_view_300.png` by 0.9 levels
//! of 255 per channel on average (`tests/integration/render.rs` checks < 2).
//!
//! # How it is fast
//!
//! Everything that does not depend on the objects is computed once in
//! [`Renderer::new`]: for every (super-)pixel the table point its ray hits and
//! the table's shading, split into the part the spotlight contributes and the
//! rest. A frame then
//!
//! 1. restores, from that background, only the rectangles the previous frame
//!    drew into (colour, shadow and depth buffers);
//! 2. ray casts each body only inside the screen rectangle it projects to
//!    (exact tangent bounds for spheres, the projected bounding box
//!    otherwise), stepping the ray along each row, with a depth buffer; the
//!    spot, over 3 m away, is evaluated once per body;
//! 3. darkens the visible table inside each body's projected shadow bounds;
//! 4. box filters only the output pixels whose super-pixels changed, this
//!    frame or the last, into a kept copy of the output, and copies that out.
//!
//! Antialiasing is supersampling (`k × k` rays per pixel, box filtered; the
//! reference's 300 → 64 resize averages too). With the default `k = 2` a
//! 64×64 frame of five objects costs about 60 µs of CPU (perspective), 70 µs
//! (perspective, cubes and cylinders) and 120 µs (top-down, where the objects
//! cover twice the pixels) on this project's 2-core build machine while it
//! was loaded by other builds: well under the 500 µs that a 2,000 steps/s
//! image environment can spend (`hal bench` and `cargo bench --bench render`
//! print the figures). After the first frame, rendering allocates nothing
//! (a test counts). Same input, same bits: there is no randomness and no
//! threading, and a frame does not depend on the frames drawn before it.
//!
//! ```
//! use hal::render::{Camera, Image, Renderer};
//! use hal::scene::generate;
//! use rand::SeedableRng;
//! let scene = generate::standard(&mut rand_chacha::ChaCha8Rng::seed_from_u64(1));
//! let mut renderer = Renderer::new(Camera::reference(), 64, 64).unwrap();
//! let mut image = Image::new(64, 64);
//! renderer.render_into(&scene.objects, None, &mut image).unwrap();
//! assert!(image.data().iter().all(|v| (0.0..=1.0).contains(v)));
//! ```

mod camera;
mod image;

pub use camera::{reference, Camera, Projection};
pub use image::Image;

use crate::scene::{Color, Material, Object, Shape, Size};
use nalgebra::{Point3, Vector3};

/// Everything that can go wrong when rendering or encoding.
#[derive(Debug, Clone, PartialEq, thiserror::Error, miette::Diagnostic)]
pub enum RenderError {
    /// a camera parameter is out of range
    #[error("invalid camera: {0}")]
    #[diagnostic(code(hal::render::camera))]
    Camera(String),
    /// an image size or supersampling factor is out of range
    #[error("invalid image size: {0}")]
    #[diagnostic(code(hal::render::size))]
    Size(String),
    /// a coordinate of an object or the pusher is NaN or infinite
    #[error("{what}: coordinate {value} is not finite")]
    #[diagnostic(code(hal::render::position))]
    NotFinite {
        /// which body ("object 3", "the pusher")
        what: String,
        /// the offending value
        value: f64,
    },
    /// pixel bytes of the wrong length
    #[error("expected {expected} RGB bytes, got {got}")]
    #[diagnostic(code(hal::render::pixels))]
    Pixels {
        /// width · height · 3
        expected: usize,
        /// what was given
        got: usize,
    },
    /// a file could not be read or written
    #[error("{path}: {message}")]
    #[diagnostic(code(hal::render::io))]
    Io {
        /// the file
        path: String,
        /// the system's message
        message: String,
    },
    /// PNG encoding failed
    #[error("cannot encode PNG: {0}")]
    #[diagnostic(code(hal::render::png))]
    PngEncode(String),
    /// PNG decoding failed
    #[error("cannot decode PNG: {0}")]
    #[diagnostic(code(hal::render::png))]
    PngDecode(String),
}

pub use crate::scene::ShapeSizes;

/// Everything a [`Renderer`] can be configured with besides camera and size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// rays per pixel along each axis, box filtered (1 = no antialiasing); 1..=8
    pub supersampling: usize,
    /// the shapes' dimensions (m)
    pub sizes: ShapeSizes,
    /// radius of the pusher sphere (m); reference 0.05
    pub pusher_radius: f64,
    /// the lights and the shadows' softness
    pub lighting: Lighting,
    /// the visible table
    pub table: Table,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            supersampling: 2,
            sizes: ShapeSizes::default(),
            pusher_radius: 0.05,
            lighting: Lighting::default(),
            table: Table::default(),
        }
    }
}

/// The lights (MuJoCo's headlight and the CLEVR-Robot scene's spotlight) and
/// the shadow softness. Intensities are per channel, in `[0, 1]` units of
/// the albedo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lighting {
    /// ambient term (MuJoCo headlight ambient 0.1)
    pub ambient: f32,
    /// diffuse intensity of the headlight, a directional light along the camera's forward axis (0.4)
    pub head_diffuse: f32,
    /// specular intensity of the headlight. MuJoCo's is 0.5, but in the
    /// reference view it adds nothing visible (the table's half vector is 45°
    /// off its normal, cos 45°^64 ≈ 0) while in a top-down view it would mirror
    /// the headlight over the whole table, so the default is 0
    pub head_specular: f32,
    /// position of the spotlight, our frame, metres (MuJoCo (0, 0, 3) = our (0, 0, 3.325))
    pub spot_position: Point3<f64>,
    /// diffuse intensity of the spotlight (0.5)
    pub spot_diffuse: f32,
    /// specular intensity of the spotlight (MuJoCo default 0.3)
    pub spot_specular: f32,
    /// spot exponent: intensity ∝ cos(angle to the spot axis)^exponent (10)
    pub spot_exponent: u32,
    /// cutoff angle of the spot cone, degrees (45)
    pub spot_cutoff_deg: f64,
    /// half-width of the shadow's soft edge, metres
    pub penumbra: f64,
}

impl Default for Lighting {
    fn default() -> Self {
        Lighting {
            ambient: 0.1,
            head_diffuse: 0.4,
            head_specular: 0.0,
            spot_position: Point3::new(0.0, 0.0, 3.0 - reference::TABLE_Z),
            spot_diffuse: 0.5,
            spot_specular: 0.3,
            spot_exponent: 10,
            spot_cutoff_deg: 45.0,
            penumbra: 0.012,
        }
    }
}

/// The visible table: a grey rectangle in the plane z = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Table {
    /// x extent, metres
    pub x: [f64; 2],
    /// y extent, metres
    pub y: [f64; 2],
    /// grey albedo (MuJoCo's default geom colour 0.5)
    pub albedo: f32,
    /// specular reflectance (MuJoCo's default material 0.5)
    pub specular: f32,
    /// Phong exponent (MuJoCo shininess 0.5 × 128)
    pub shininess: f32,
}

impl Default for Table {
    /// The CLEVR-Robot plane: centre (0, 0.5), half size 1 × 1.
    fn default() -> Self {
        Table { x: [-1.0, 1.0], y: [-0.5, 1.5], albedo: 0.5, specular: 0.5, shininess: 64.0 }
    }
}

/// The albedo (linear RGB in `[0, 1]`) of an object colour: CLEVR-Robot's
/// RGBA for its five colours, CLEVR v1.0's for gray, brown and yellow.
pub fn albedo(c: Color) -> [f32; 3] {
    match c {
        Color::Red => [1.0, 0.1, 0.1],
        Color::Blue => [0.2, 0.5, 1.0],
        Color::Green => [0.2, 1.0, 0.0],
        Color::Purple => [0.8, 0.2, 1.0],
        Color::Cyan => [0.2, 1.0, 1.0],
        Color::Gray => [87.0 / 255.0, 87.0 / 255.0, 87.0 / 255.0],
        Color::Brown => [129.0 / 255.0, 74.0 / 255.0, 25.0 / 255.0],
        Color::Yellow => [1.0, 238.0 / 255.0, 51.0 / 255.0],
    }
}

/// The albedo of the pusher (white).
pub const PUSHER_ALBEDO: [f32; 3] = [1.0, 1.0, 1.0];

/// Surface response of a material: (specular, Phong exponent, emission).
fn material(m: Material) -> (f32, f32, f32) {
    match m {
        // CLEVR-Robot rubber: specular 0, shininess 0.1
        Material::Rubber => (0.0, 12.8, 0.0),
        // CLEVR-Robot metal: specular 1, shininess 1, emission 0.2
        Material::Metal => (1.0, 128.0, 0.2),
    }
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    Sphere { r: f64 },
    Cube { h: f64 },
    Cylinder { r: f64, hh: f64 },
}

/// One body of a frame, in render form.
#[derive(Debug, Clone, Copy)]
struct Prim {
    kind: Kind,
    c: Point3<f64>,
    /// half extents of the axis-aligned bounding box
    half: Vector3<f64>,
    albedo: [f32; 3],
    specular: f32,
    shininess: f32,
    emission: f32,
}

impl Prim {
    fn new(kind: Kind, c: Point3<f64>, albedo: [f32; 3], (specular, shininess, emission): (f32, f32, f32)) -> Prim {
        let half = match kind {
            Kind::Sphere { r } => Vector3::new(r, r, r),
            Kind::Cube { h } => Vector3::new(h, h, h),
            Kind::Cylinder { r, hh } => Vector3::new(r, r, hh),
        };
        Prim { kind, c, half, albedo, specular, shininess, emission }
    }

    /// Nearest hit of the ray `o + t d` (`d` need not be unit) with `t > 0`: (t, outward unit normal).
    #[inline]
    fn intersect(&self, o: Point3<f64>, d: Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        let oc = o - self.c;
        match self.kind {
            Kind::Sphere { r } => {
                let (a, b) = (d.norm_squared(), oc.dot(&d));
                let disc = b * b - a * (oc.norm_squared() - r * r);
                if disc < 0.0 {
                    return None;
                }
                let t = (-b - disc.sqrt()) / a;
                (t > 1e-9).then(|| (t, (oc + d * t) / r))
            }
            Kind::Cube { h } => {
                let (mut t0, mut t1, mut axis) = (f64::NEG_INFINITY, f64::INFINITY, 0);
                for k in 0..3 {
                    if d[k].abs() < 1e-12 {
                        if oc[k].abs() > h {
                            return None;
                        }
                        continue;
                    }
                    let inv = 1.0 / d[k];
                    let (mut a, mut b) = ((-h - oc[k]) * inv, (h - oc[k]) * inv);
                    if a > b {
                        std::mem::swap(&mut a, &mut b);
                    }
                    if a > t0 {
                        t0 = a;
                        axis = k;
                    }
                    t1 = t1.min(b);
                }
                if t0 > t1 || t0 <= 1e-9 {
                    return None;
                }
                let mut n = Vector3::zeros();
                n[axis] = -d[axis].signum();
                Some((t0, n))
            }
            Kind::Cylinder { r, hh } => {
                let mut best: Option<(f64, Vector3<f64>)> = None;
                let a = d.x * d.x + d.y * d.y;
                if a > 1e-12 {
                    let b = oc.x * d.x + oc.y * d.y;
                    let disc = b * b - a * (oc.x * oc.x + oc.y * oc.y - r * r);
                    if disc >= 0.0 {
                        let t = (-b - disc.sqrt()) / a;
                        let z = oc.z + t * d.z;
                        if t > 1e-9 && z.abs() <= hh {
                            let p = oc + d * t;
                            best = Some((t, Vector3::new(p.x / r, p.y / r, 0.0)));
                        }
                    }
                }
                if d.z.abs() > 1e-12 {
                    // the cap facing the ray
                    let cap = -d.z.signum() * hh;
                    let t = (cap - oc.z) / d.z;
                    let (x, y) = (oc.x + t * d.x, oc.y + t * d.y);
                    if t > 1e-9 && x * x + y * y <= r * r && best.is_none_or(|(tb, _)| t < tb) {
                        best = Some((t, Vector3::new(0.0, 0.0, cap.signum())));
                    }
                }
                best
            }
        }
    }

    /// How much of the light this body blocks on the shadow ray from table
    /// point `p` along unit `u` towards the light, in `[0, 1]`, with a soft
    /// edge of half-width `w`.
    #[inline]
    fn occlusion(&self, p: Point3<f64>, u: Vector3<f64>, w: f64) -> f64 {
        let v = self.c - p;
        let signed = match self.kind {
            Kind::Sphere { r } => {
                let along = v.dot(&u);
                if along <= 0.0 {
                    return 0.0;
                }
                (v.norm_squared() - along * along).max(0.0).sqrt() - r
            }
            Kind::Cube { h } => {
                let (q, _) = at_height(p, u, self.c.z);
                let (dx, dy) = ((q.0 - self.c.x).abs() - h, (q.1 - self.c.y).abs() - h);
                let outside = (dx.max(0.0).powi(2) + dy.max(0.0).powi(2)).sqrt();
                outside + dx.max(dy).min(0.0)
            }
            Kind::Cylinder { r, .. } => {
                let (q, _) = at_height(p, u, self.c.z);
                ((q.0 - self.c.x).powi(2) + (q.1 - self.c.y).powi(2)).sqrt() - r
            }
        };
        1.0 - smoothstep(-w, w, signed)
    }
}

/// Where the ray `p + s u` crosses height `z`: ((x, y), s).
#[inline]
fn at_height(p: Point3<f64>, u: Vector3<f64>, z: f64) -> ((f64, f64), f64) {
    let s = (z - p.z) / u.z;
    ((p.x + s * u.x, p.y + s * u.y), s)
}

#[inline]
fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A renderer for one camera and image size. It owns its scratch buffers:
/// after the first frame, [`Renderer::render_into`] allocates nothing.
#[derive(Debug, Clone)]
pub struct Renderer {
    camera: Camera,
    width: usize,
    height: usize,
    ss: usize,
    sizes: ShapeSizes,
    pusher_radius: f64,
    lighting: Lighting,
    table: Table,
    cos_cutoff: f64,
    rays: RayGrid,
    // per super-pixel, fixed by the camera:
    /// table point hit by the pixel's ray (NaN when the ray misses the table)
    table_xy: Vec<[f64; 2]>,
    /// grey table shading without the spotlight
    table_base: Vec<f32>,
    /// grey table shading the spotlight adds where lit
    table_spot: Vec<f32>,
    /// the empty scene's colours
    background: Vec<[f32; 3]>,
    // per frame:
    color: Vec<[f32; 3]>,
    lit: Vec<f32>,
    depth: Vec<f64>,
    prims: Vec<Prim>,
    /// super-pixel rectangles the last frame changed (restored at the next)
    dirty: Vec<Rect>,
    /// super-pixel rectangles this frame changes
    touched: Vec<Rect>,
    /// the last frame, box filtered to the output size (HWC)
    filtered: Vec<f32>,
    /// per output pixel, the last frame that queued it for filtering
    stamp: Vec<u32>,
    /// frame counter for `stamp`
    frame: u32,
    /// output pixels (x, y) to filter this frame
    todo: Vec<(u16, u16)>,
}

/// A super-pixel rectangle: x0..x1, y0..y1.
type Rect = (usize, usize, usize, usize);

/// Rays of a pixel grid as an affine function of the pixel index: the ray of
/// super-pixel (px, py) is `base + px · du + py · dv`, a direction (perspective,
/// normalised on use) or an origin (orthographic, direction `forward`).
#[derive(Debug, Clone, Copy)]
struct RayGrid {
    perspective: bool,
    base: Vector3<f64>,
    du: Vector3<f64>,
    dv: Vector3<f64>,
}

impl RayGrid {
    fn new(camera: &Camera, sw: usize, sh: usize) -> RayGrid {
        let aspect = sw as f64 / sh as f64;
        let (half_w, half_h, perspective, centre) = match camera.projection {
            Projection::Perspective { fovy_deg } => {
                let t = (fovy_deg.to_radians() / 2.0).tan();
                (t * aspect, t, true, camera.forward)
            }
            Projection::Orthographic { half_height } => (half_height * aspect, half_height, false, camera.eye.coords),
        };
        let du = camera.right * (2.0 * half_w / sw as f64);
        let dv = -camera.up * (2.0 * half_h / sh as f64);
        // centre of pixel (0, 0): u = −1 + 1/sw, v = 1 − 1/sh
        let base = centre - camera.right * half_w + camera.up * half_h + (du + dv) * 0.5;
        RayGrid { perspective, base, du, dv }
    }
}

/// Largest accepted width or height, pixels.
pub const MAX_SIDE: usize = 4096;

impl Renderer {
    /// A renderer of `width × height` images through `camera` with the
    /// default options (2 × 2 supersampling, the reference's bodies and lights).
    pub fn new(camera: Camera, width: usize, height: usize) -> Result<Renderer, RenderError> {
        Renderer::with_options(camera, width, height, RenderOptions::default())
    }

    /// A renderer with explicit options. Fails on a size outside
    /// 1..=[`MAX_SIDE`], supersampling outside 1..=8, or a body size or
    /// penumbra that is not positive and finite.
    pub fn with_options(
        camera: Camera,
        width: usize,
        height: usize,
        options: RenderOptions,
    ) -> Result<Renderer, RenderError> {
        let RenderOptions { supersampling, sizes, pusher_radius, lighting, table } = options;
        let small_scale = sizes.small_scale;
        if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
            return Err(RenderError::Size(format!("{width}×{height}: each side must lie in 1..={MAX_SIDE}")));
        }
        if !(1..=8).contains(&supersampling) {
            return Err(RenderError::Size(format!("supersampling {supersampling}: must lie in 1..=8")));
        }
        let size_values = [
            sizes.sphere_radius,
            sizes.cube_half_extent,
            sizes.cylinder_radius,
            sizes.cylinder_half_height,
            pusher_radius,
            small_scale,
        ];
        if !size_values.iter().all(|v| v.is_finite() && *v > 0.0) {
            return Err(RenderError::Size(format!(
                "every body size must be positive and finite: {sizes:?}, pusher radius {pusher_radius}, \
                 small scale {small_scale}"
            )));
        }
        if !(lighting.penumbra.is_finite() && lighting.penumbra > 0.0) {
            return Err(RenderError::Size(format!("shadow penumbra must be positive, got {}", lighting.penumbra)));
        }
        let mut r = Renderer {
            camera,
            width,
            height,
            ss: supersampling,
            sizes,
            pusher_radius,
            lighting,
            table,
            cos_cutoff: lighting.spot_cutoff_deg.to_radians().cos(),
            rays: RayGrid::new(&camera, width * supersampling, height * supersampling),
            table_xy: vec![],
            table_base: vec![],
            table_spot: vec![],
            background: vec![],
            color: vec![],
            lit: vec![],
            depth: vec![],
            prims: Vec::with_capacity(16),
            dirty: Vec::with_capacity(32),
            touched: Vec::with_capacity(32),
            filtered: vec![],
            stamp: vec![0; width * height],
            frame: 0,
            todo: Vec::with_capacity(width * height),
        };
        r.precompute();
        Ok(r)
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Output width, pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Output height, pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The shape sizes in use.
    pub fn sizes(&self) -> &ShapeSizes {
        &self.sizes
    }

    /// The pusher's radius in use (m).
    pub fn pusher_radius(&self) -> f64 {
        self.pusher_radius
    }

    fn sw(&self) -> usize {
        self.width * self.ss
    }

    fn sh(&self) -> usize {
        self.height * self.ss
    }

    fn aspect(&self) -> f64 {
        self.width as f64 / self.height as f64
    }

    /// The ray of super-pixel (`px`, `py`): origin and unit direction.
    #[inline]
    fn pixel_ray(&self, px: usize, py: usize) -> (Point3<f64>, Vector3<f64>) {
        let g = &self.rays;
        let step = g.base + g.du * px as f64 + g.dv * py as f64;
        if g.perspective {
            (self.camera.eye, step.normalize())
        } else {
            (Point3::from(step), self.camera.forward)
        }
    }

    /// Spotlight factor at `x`: (unit direction to the light, cos^exponent of the off-axis angle, or 0 outside the cone).
    #[inline]
    fn spot(&self, x: Point3<f64>) -> (Vector3<f64>, f32) {
        let l = (self.lighting.spot_position - x).normalize();
        // the spot points straight down
        let cos_axis = l.z;
        if cos_axis < self.cos_cutoff {
            (l, 0.0)
        } else {
            (l, powi(cos_axis as f32, self.lighting.spot_exponent))
        }
    }

    /// Diffuse factor and white specular of a surface point with normal `n`
    /// seen along `d`, lit by the spot as `(l, s)` = [`Self::spot`].
    /// Returns (headlight + ambient diffuse, spot diffuse, headlight specular, spot specular).
    #[inline]
    fn light(
        &self,
        (l, s): (Vector3<f64>, f32),
        n: Vector3<f64>,
        d: Vector3<f64>,
        specular: bool,
        shininess: f32,
    ) -> [f32; 4] {
        let lg = &self.lighting;
        let to_head = -self.camera.forward;
        let head = lg.ambient + lg.head_diffuse * (n.dot(&to_head).max(0.0) as f32);
        let ndl = n.dot(&l).max(0.0) as f32;
        let spot = lg.spot_diffuse * s * ndl;
        if !specular {
            return [head, spot, 0.0, 0.0];
        }
        let view = -d.normalize();
        let head_spec = phong(n, to_head, view, shininess) * lg.head_specular;
        let spot_spec = if ndl > 0.0 { phong(n, l, view, shininess) * lg.spot_specular * s } else { 0.0 };
        [head, spot, head_spec, spot_spec]
    }

    fn precompute(&mut self) {
        let n = self.sw() * self.sh();
        self.table_xy = vec![[f64::NAN; 2]; n];
        self.table_base = vec![0.0; n];
        self.table_spot = vec![0.0; n];
        self.background = vec![[0.0; 3]; n];
        self.color = vec![[0.0; 3]; n];
        self.lit = vec![1.0; n];
        self.depth = vec![f64::INFINITY; n];
        let t = self.table;
        for py in 0..self.sh() {
            for px in 0..self.sw() {
                let (o, d) = self.pixel_ray(px, py);
                if d.z >= -1e-12 {
                    continue;
                }
                let s = -o.z / d.z;
                let x = o + d * s;
                if s <= 0.0 || x.x < t.x[0] || x.x > t.x[1] || x.y < t.y[0] || x.y > t.y[1] {
                    continue;
                }
                let i = py * self.sw() + px;
                let [head, spot, head_spec, spot_spec] =
                    self.light(self.spot(x), Vector3::z(), d, t.specular > 0.0, t.shininess);
                self.table_xy[i] = [x.x, x.y];
                self.table_base[i] = t.albedo * head + t.specular * head_spec;
                self.table_spot[i] = t.albedo * spot + t.specular * spot_spec;
                let g = self.table_base[i] + self.table_spot[i];
                self.background[i] = [g; 3];
            }
        }
        self.color.copy_from_slice(&self.background);
        self.filtered = vec![0.0; self.width * self.height * 3];
        self.downsample_all();
    }

    fn prim_of(&self, o: &Object) -> Prim {
        let k = if o.size == Size::Small { self.sizes.small_scale } else { 1.0 };
        let s = &self.sizes;
        let kind = match o.shape {
            Shape::Sphere => Kind::Sphere { r: s.sphere_radius * k },
            Shape::Cube => Kind::Cube { h: s.cube_half_extent * k },
            Shape::Cylinder => Kind::Cylinder { r: s.cylinder_radius * k, hh: s.cylinder_half_height * k },
        };
        Prim::new(kind, o.position, albedo(o.color), material(o.material))
    }

    /// The super-pixel rectangle (x0..x1, y0..y1) covering the projections of `points`.
    fn screen_rect(&self, points: impl Iterator<Item = Point3<f64>>) -> (usize, usize, usize, usize) {
        let (sw, sh) = (self.sw() as f64, self.sh() as f64);
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for p in points {
            let Some((u, v)) = self.camera.project(p, self.aspect()) else {
                return (0, self.sw(), 0, self.sh());
            };
            let (x, y) = ((u + 1.0) / 2.0 * sw, (1.0 - v) / 2.0 * sh);
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        let clamp = |v: f64, hi: f64| v.clamp(0.0, hi) as usize;
        (
            clamp(x0.floor() - 1.0, sw),
            clamp(x1.ceil() + 1.0, sw),
            clamp(y0.floor() - 1.0, sh),
            clamp(y1.ceil() + 1.0, sh),
        )
    }

    /// Render `objects` (and the pusher, when given) into `out`, which is
    /// resized to this renderer's size if needed. Fails on a non-finite position.
    pub fn render_into(
        &mut self,
        objects: &[Object],
        pusher: Option<Point3<f64>>,
        out: &mut Image,
    ) -> Result<(), RenderError> {
        for (i, o) in objects.iter().enumerate() {
            if let Some(&v) = o.position.iter().find(|v| !v.is_finite()) {
                return Err(RenderError::NotFinite { what: format!("object {i}"), value: v });
            }
        }
        if let Some(&v) = pusher.as_ref().and_then(|p| p.iter().find(|v| !v.is_finite())) {
            return Err(RenderError::NotFinite { what: "the pusher".into(), value: v });
        }
        let mut prims = std::mem::take(&mut self.prims);
        prims.clear();
        prims.extend(objects.iter().map(|o| self.prim_of(o)));
        if let Some(p) = pusher {
            let r = self.pusher_radius;
            prims.push(Prim::new(Kind::Sphere { r }, p, PUSHER_ALBEDO, material(Material::Rubber)));
        }
        // undo the last frame where it drew
        let mut dirty = std::mem::take(&mut self.dirty);
        for &r in &dirty {
            self.restore(r);
        }
        self.touched.clear();
        // objects first: the shadow pass then skips every pixel an object covers
        for p in &prims {
            self.draw(p);
        }
        for p in &prims {
            self.shadow(p);
        }
        // re-filter what the last frame and this one touched
        let touched = std::mem::take(&mut self.touched);
        self.frame = self.frame.wrapping_add(1);
        if self.frame == 0 {
            self.stamp.fill(0);
            self.frame = 1;
        }
        let mut todo = std::mem::take(&mut self.todo);
        todo.clear();
        for &(x0, x1, y0, y1) in dirty.iter().chain(&touched) {
            let ss = self.ss;
            for y in y0 / ss..y1.div_ceil(ss).min(self.height) {
                for x in x0 / ss..x1.div_ceil(ss).min(self.width) {
                    let i = y * self.width + x;
                    if self.stamp[i] != self.frame {
                        self.stamp[i] = self.frame;
                        todo.push((x as u16, y as u16));
                    }
                }
            }
        }
        for &(x, y) in &todo {
            self.downsample_pixel(usize::from(x), usize::from(y));
        }
        self.todo = todo;
        dirty.clear();
        self.dirty = touched;
        self.touched = dirty;
        self.prims = prims;
        out.resize(self.width, self.height);
        out.data_mut().copy_from_slice(&self.filtered);
        Ok(())
    }

    /// Render into a new image.
    pub fn render(&mut self, objects: &[Object], pusher: Option<Point3<f64>>) -> Result<Image, RenderError> {
        let mut img = Image::new(self.width, self.height);
        self.render_into(objects, pusher, &mut img)?;
        Ok(img)
    }

    /// Darken the visible table inside the shadow of `p` (run after every body is drawn).
    fn shadow(&mut self, p: &Prim) {
        let lp = self.lighting.spot_position;
        let w = self.lighting.penumbra;
        // the table-plane bounds of the shadow of p's bounding box, seen from the light
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for k in 0..8 {
            let q = p.c + Vector3::new(sign(k, 0) * p.half.x, sign(k, 1) * p.half.y, sign(k, 2) * p.half.z);
            let qz = q.z.max(0.0);
            if qz >= lp.z {
                return; // a body above the light casts no shadow on the table
            }
            let s = lp.z / (lp.z - qz);
            let (x, y) = (lp.x + (q.x - lp.x) * s, lp.y + (q.y - lp.y) * s);
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        let (x0, x1, y0, y1) = (x0 - 2.0 * w, x1 + 2.0 * w, y0 - 2.0 * w, y1 + 2.0 * w);
        let corners = [(x0, y0), (x1, y0), (x0, y1), (x1, y1)].map(|(x, y)| Point3::new(x, y, 0.0));
        let (px0, px1, py0, py1) = self.screen_rect(corners.into_iter());
        self.touched.push((px0, px1, py0, py1));
        let sw = self.sw();
        for py in py0..py1 {
            for px in px0..px1 {
                let i = py * sw + px;
                let [tx, ty] = self.table_xy[i];
                if self.depth[i] < f64::INFINITY || tx.is_nan() || tx < x0 || tx > x1 || ty < y0 || ty > y1 {
                    continue;
                }
                let tp = Point3::new(tx, ty, 0.0);
                let u = (lp - tp).normalize();
                let occ = p.occlusion(tp, u, w) as f32;
                if occ > 0.0 {
                    self.lit[i] *= 1.0 - occ;
                    let g = self.table_base[i] + self.table_spot[i] * self.lit[i];
                    self.color[i] = [g; 3];
                }
            }
        }
    }

    /// The super-pixel rectangle covering a sphere: exact tangent bounds
    /// (perspective) or centre ± radius (orthographic); `None` when the sphere
    /// reaches behind the eye.
    fn sphere_rect(&self, c: Point3<f64>, r: f64) -> Option<(usize, usize, usize, usize)> {
        let cam = &self.camera;
        let d = c - cam.eye;
        let (x, y, z) = (d.dot(&cam.right), d.dot(&cam.up), d.dot(&cam.forward));
        let (sw, sh) = (self.sw() as f64, self.sh() as f64);
        // bounds in units of the image-plane half extents
        let (u0, u1, v0, v1) = match cam.projection {
            Projection::Perspective { fovy_deg } => {
                if z <= r + 1e-6 {
                    return None;
                }
                let t = (fovy_deg.to_radians() / 2.0).tan();
                let zz = z * z - r * r;
                let bound = |a: f64| {
                    let s = r * (a * a + zz).sqrt();
                    ((a * z - s) / zz, (a * z + s) / zz)
                };
                let (a0, a1) = bound(x);
                let (b0, b1) = bound(y);
                (a0 / (t * self.aspect()), a1 / (t * self.aspect()), b0 / t, b1 / t)
            }
            Projection::Orthographic { half_height } => {
                let hw = half_height * self.aspect();
                ((x - r) / hw, (x + r) / hw, (y - r) / half_height, (y + r) / half_height)
            }
        };
        let clamp = |v: f64, hi: f64| v.clamp(0.0, hi) as usize;
        let (x0, x1) = ((u0 + 1.0) / 2.0 * sw, (u1 + 1.0) / 2.0 * sw);
        let (y0, y1) = ((1.0 - v1) / 2.0 * sh, (1.0 - v0) / 2.0 * sh);
        Some((
            clamp(x0.floor() - 1.0, sw),
            clamp(x1.ceil() + 1.0, sw),
            clamp(y0.floor() - 1.0, sh),
            clamp(y1.ceil() + 1.0, sh),
        ))
    }

    /// Ray cast `p` inside its screen rectangle.
    fn draw(&mut self, p: &Prim) {
        let rect = match p.kind {
            Kind::Sphere { r } => self.sphere_rect(p.c, r),
            _ => None,
        };
        let (px0, px1, py0, py1) = rect.unwrap_or_else(|| {
            self.screen_rect(
                (0..8).map(|k| p.c + Vector3::new(sign(k, 0) * p.half.x, sign(k, 1) * p.half.y, sign(k, 2) * p.half.z)),
            )
        });
        self.touched.push((px0, px1, py0, py1));
        // the spot is over 3 m away: its direction varies by under 2.5° across
        // a body, so it is evaluated once, at the body's centre
        let light = self.spot(p.c);
        let (sw, g) = (self.sw(), self.rays);
        for py in py0..py1 {
            // step along the row; perspective directions stay unnormalised (the
            // depth buffer compares t of one pixel's ray only, so units agree)
            let mut step = g.base + g.du * px0 as f64 + g.dv * py as f64;
            for px in px0..px1 {
                let (o, d) =
                    if g.perspective { (self.camera.eye, step) } else { (Point3::from(step), self.camera.forward) };
                step += g.du;
                let Some((t, n)) = p.intersect(o, d) else { continue };
                let i = py * sw + px;
                if t >= self.depth[i] {
                    continue;
                }
                self.depth[i] = t;
                let [head, spot, head_spec, spot_spec] = self.light(light, n, d, p.specular > 0.0, p.shininess);
                let diffuse = head + spot + p.emission;
                let spec = p.specular * (head_spec + spot_spec);
                self.color[i] = p.albedo.map(|a| (a * diffuse + spec).min(1.0));
            }
        }
    }

    /// Reset the per-frame buffers inside super-pixel rectangle `r` to the empty table.
    fn restore(&mut self, (x0, x1, y0, y1): Rect) {
        let sw = self.sw();
        for y in y0..y1 {
            let row = y * sw;
            self.color[row + x0..row + x1].copy_from_slice(&self.background[row + x0..row + x1]);
            self.lit[row + x0..row + x1].fill(1.0);
            self.depth[row + x0..row + x1].fill(f64::INFINITY);
        }
    }

    /// Box-filter the super-pixels of output pixel (`x`, `y`) into the filtered frame.
    #[inline]
    fn downsample_pixel(&mut self, x: usize, y: usize) {
        let (ss, sw) = (self.ss, self.sw());
        let i = y * self.width + x;
        let mut acc = [0.0f32; 3];
        if ss == 2 {
            let row = 2 * y * sw + 2 * x;
            let (a, b) = (&self.color[row..row + 2], &self.color[row + sw..row + sw + 2]);
            acc = std::array::from_fn(|k| (a[0][k] + a[1][k]) + (b[0][k] + b[1][k]));
        } else {
            for sy in 0..ss {
                let row = (y * ss + sy) * sw + x * ss;
                for c in &self.color[row..row + ss] {
                    acc[0] += c[0];
                    acc[1] += c[1];
                    acc[2] += c[2];
                }
            }
        }
        let norm = 1.0 / (ss * ss) as f32;
        for (o, a) in self.filtered[i * 3..i * 3 + 3].iter_mut().zip(acc) {
            *o = (a * norm).clamp(0.0, 1.0);
        }
    }

    /// Box-filter every output pixel into the filtered frame.
    fn downsample_all(&mut self) {
        for y in 0..self.height {
            for x in 0..self.width {
                self.downsample_pixel(x, y);
            }
        }
    }
}

/// `x^n` by repeated squaring, inline (`f32::powi` with a run-time exponent is a library call).
#[inline]
fn powi(mut x: f32, mut n: u32) -> f32 {
    let mut acc = 1.0;
    while n > 0 {
        if n & 1 == 1 {
            acc *= x;
        }
        x *= x;
        n >>= 1;
    }
    acc
}

/// ±1 for bit `b` of corner index `k`.
#[inline]
fn sign(k: usize, b: usize) -> f64 {
    if k >> b & 1 == 1 {
        1.0
    } else {
        -1.0
    }
}

/// Blinn–Phong: (n · h)^shininess with h halfway between the light and view directions.
#[inline]
fn phong(n: Vector3<f64>, l: Vector3<f64>, v: Vector3<f64>, shininess: f32) -> f32 {
    let h = (l + v).normalize();
    (n.dot(&h).max(0.0) as f32).powf(shininess)
}
