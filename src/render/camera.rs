//! Cameras: the reference's MuJoCo free camera (perspective) and a top-down
//! orthographic view of the table.
//!
//! A MuJoCo free camera is given by azimuth, elevation, distance and a look-at
//! point; its forward direction is `(cos e · cos a, cos e · sin a, sin e)`, it
//! sits `distance` behind the look-at point along that direction, its right
//! vector is `forward × z` and its field of view `fovy` is vertical (MuJoCo's
//! default 45°). [`Camera::reference`] is the CLEVR-Robot camera of docs/design.md §3
//! moved into our frame (see the module docs of [`crate::render`] for the
//! height offset).

use super::RenderError;
use nalgebra::{Point3, Vector3};

/// How rays leave the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// a pinhole camera with this vertical field of view (degrees)
    Perspective {
        /// vertical field of view, degrees, in (0, 180)
        fovy_deg: f64,
    },
    /// parallel rays; the image covers `2 · half_height` metres vertically
    Orthographic {
        /// half the height of the viewed rectangle, metres
        half_height: f64,
    },
}

/// A camera: a position, an orthonormal frame and a projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// the eye (perspective) or the centre of the image plane (orthographic)
    pub eye: Point3<f64>,
    /// unit viewing direction
    pub forward: Vector3<f64>,
    /// unit vector pointing to the image's right
    pub right: Vector3<f64>,
    /// unit vector pointing to the image's top
    pub up: Vector3<f64>,
    /// the projection
    pub projection: Projection,
}

/// The reference's camera parameters (docs/design.md §3), in MuJoCo's frame.
pub mod reference {
    /// azimuth, degrees
    pub const AZIMUTH_DEG: f64 = 90.0;
    /// elevation, degrees
    pub const ELEVATION_DEG: f64 = -45.0;
    /// distance from the look-at point, metres
    pub const DISTANCE: f64 = 2.37;
    /// look-at point in MuJoCo's frame
    pub const LOOKAT: [f64; 3] = [-0.12, 0.22, -0.235];
    /// MuJoCo's default vertical field of view, degrees
    pub const FOVY_DEG: f64 = 45.0;
    /// height of the table surface in MuJoCo's frame: the CLEVR-Robot scene
    /// puts a plane at z = −0.325 and every object at z = −0.325 + radius.
    /// Our table surface is z = 0, so MuJoCo z = our z − 0.325.
    pub const TABLE_Z: f64 = -0.325;
}

impl Camera {
    /// A MuJoCo free camera (angles in degrees, `lookat` in our frame).
    pub fn mujoco_free(
        azimuth_deg: f64,
        elevation_deg: f64,
        distance: f64,
        lookat: Point3<f64>,
        fovy_deg: f64,
    ) -> Result<Camera, RenderError> {
        let finite = [azimuth_deg, elevation_deg, distance, fovy_deg].iter().all(|v| v.is_finite())
            && lookat.iter().all(|v| v.is_finite());
        if !finite {
            return Err(RenderError::Camera("camera parameters must be finite".into()));
        }
        if distance <= 0.0 {
            return Err(RenderError::Camera(format!("camera distance must be positive, got {distance}")));
        }
        if elevation_deg.abs() >= 90.0 {
            return Err(RenderError::Camera(format!(
                "free-camera elevation must lie strictly between −90° and 90°, got {elevation_deg}°"
            )));
        }
        check_fovy(fovy_deg)?;
        let (a, e) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
        let forward = Vector3::new(e.cos() * a.cos(), e.cos() * a.sin(), e.sin());
        let right = forward.cross(&Vector3::z()).normalize();
        let up = right.cross(&forward);
        Ok(Camera {
            eye: lookat - distance * forward,
            forward,
            right,
            up,
            projection: Projection::Perspective { fovy_deg },
        })
    }

    /// The reference CLEVR-Robot camera: azimuth 90°, elevation −45°, distance
    /// 2.37, looking at MuJoCo (−0.12, 0.22, −0.235) = our (−0.12, 0.22, 0.09),
    /// fovy 45°.
    pub fn reference() -> Camera {
        let [x, y, z] = reference::LOOKAT;
        Camera::mujoco_free(
            reference::AZIMUTH_DEG,
            reference::ELEVATION_DEG,
            reference::DISTANCE,
            Point3::new(x, y, z - reference::TABLE_Z),
            reference::FOVY_DEG,
        )
        .expect("the reference camera is valid")
    }

    /// An orthographic camera looking straight down at `center` (on the
    /// table), showing `2 · half_height` metres along y; +x is right and +y is
    /// up in the image (the far side of the perspective view is at the top
    /// there too).
    pub fn orthographic_top(center: [f64; 2], half_height: f64) -> Result<Camera, RenderError> {
        if !(half_height.is_finite() && half_height > 0.0 && center.iter().all(|v| v.is_finite())) {
            return Err(RenderError::Camera(format!(
                "top-down camera needs a finite centre and a positive half height, got {center:?}, {half_height}"
            )));
        }
        Ok(Camera {
            eye: Point3::new(center[0], center[1], 10.0),
            forward: -Vector3::z(),
            right: Vector3::x(),
            up: Vector3::y(),
            projection: Projection::Orthographic { half_height },
        })
    }

    /// The top-down view of the area inside the walls (x ∈ [−0.6, 0.6],
    /// y ∈ [−0.3, 0.7]) with a 0.05 margin: centre (0, 0.2), 1.3 m across.
    pub fn top_down() -> Camera {
        Camera::orthographic_top([0.0, 0.2], 0.65).expect("valid")
    }

    /// The ray through normalised image coordinates (`u`, `v`) ∈ [−1, 1]²
    /// (`u` right, `v` up; `aspect` = width / height): origin and unit direction.
    #[inline]
    pub fn ray(&self, u: f64, v: f64, aspect: f64) -> (Point3<f64>, Vector3<f64>) {
        match self.projection {
            Projection::Perspective { fovy_deg } => {
                let t = (fovy_deg.to_radians() / 2.0).tan();
                let d = self.forward + self.right * (u * t * aspect) + self.up * (v * t);
                (self.eye, d.normalize())
            }
            Projection::Orthographic { half_height } => {
                let o = self.eye + self.right * (u * half_height * aspect) + self.up * (v * half_height);
                (o, self.forward)
            }
        }
    }

    /// The normalised image coordinates (`u`, `v`) of a point, or `None` when
    /// it lies behind a perspective camera.
    #[inline]
    pub fn project(&self, p: Point3<f64>, aspect: f64) -> Option<(f64, f64)> {
        let d = p - self.eye;
        let (x, y, z) = (d.dot(&self.right), d.dot(&self.up), d.dot(&self.forward));
        match self.projection {
            Projection::Perspective { fovy_deg } => {
                if z <= 1e-6 {
                    return None;
                }
                let t = (fovy_deg.to_radians() / 2.0).tan();
                Some((x / (z * t * aspect), y / (z * t)))
            }
            Projection::Orthographic { half_height } => Some((x / (half_height * aspect), y / half_height)),
        }
    }
}

fn check_fovy(fovy_deg: f64) -> Result<(), RenderError> {
    if fovy_deg > 0.0 && fovy_deg < 180.0 {
        Ok(())
    } else {
        Err(RenderError::Camera(format!("field of view must lie strictly between 0° and 180°, got {fovy_deg}°")))
    }
}
