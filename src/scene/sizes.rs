//! Physical sizes of the object shapes, shared by the world (bodies for the
//! physics backend), the renderer and the recorder, so that what is simulated
//! is what is drawn.

use super::Shape;

/// Dimensions (m) of each shape. The default is the reference CLEVR-Robot
/// ball (radius 0.13) and, for the diverse setting, a cube and a cylinder of
/// about the same footprint.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeSizes {
    /// sphere radius (m); reference 0.13
    pub sphere_radius: f64,
    /// half the edge of a cube (m)
    pub cube_half_extent: f64,
    /// cylinder radius (m)
    pub cylinder_radius: f64,
    /// half the height of a cylinder (m)
    pub cylinder_half_height: f64,
}

impl Default for ShapeSizes {
    fn default() -> Self {
        ShapeSizes { sphere_radius: 0.13, cube_half_extent: 0.11, cylinder_radius: 0.13, cylinder_half_height: 0.13 }
    }
}

impl ShapeSizes {
    /// Height (m) of the centre of a `shape` resting on the table plane z = 0.
    pub fn resting_height(&self, shape: Shape) -> f64 {
        match shape {
            Shape::Sphere => self.sphere_radius,
            Shape::Cube => self.cube_half_extent,
            Shape::Cylinder => self.cylinder_half_height,
        }
    }

    /// Radius (m) of the smallest disc about the centre containing the
    /// shape's footprint (a cube's is its half extent times √2).
    pub fn bounding_radius(&self, shape: Shape) -> f64 {
        match shape {
            Shape::Sphere => self.sphere_radius,
            Shape::Cube => self.cube_half_extent * std::f64::consts::SQRT_2,
            Shape::Cylinder => self.cylinder_radius,
        }
    }
}
