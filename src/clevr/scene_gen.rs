//! Seeded CLEVR v1.0 scenes, by the placement rules of CLEVR's `render_images.py`
//! (`add_random_objects`), without rendering.
//!
//! - 3 to 10 objects (uniform); each gets a size (large r = 0.7, small r = 0.35),
//!   then a position x, y ~ U(−3, 3) that is at least `min_dist` (0.25) from every
//!   earlier object surface to surface (`dist − r − r' ≥ min_dist`) and, along
//!   each of the four camera directions, either exactly aligned or at least
//!   `margin` (0.4) away (`0 < dot(p − p', u) < margin` is refused). After
//!   `max_retries` (50) failed draws for one object the whole scene restarts.
//! - Then a shape (cube, sphere, cylinder), colour (CLEVR's 8) and material
//!   (rubber, metal), uniformly; a cube's radius is divided by √2, and the
//!   object stands on the table: its centre is (x, y, r).
//! - `relationships` are computed by [`super::clevr_relationships`] with CLEVR's
//!   margin 0.2, and stored in the scene, so every evaluator sees CLEVR's graph.
//!
//! The render-time visibility check (occluded objects) has no counterpart:
//! there is no image. Everything is drawn from the one `Rng` passed in, so the
//! same seed gives the same scene.

use super::engine::clevr_relationships;
use crate::scene::{Color, Directions, Material, Object, Scene, Shape, Size, MAX_OBJECTS};
use nalgebra::Point3;
use rand::seq::IndexedRandom;
use rand::Rng;

/// Parameters of the scene generator, CLEVR's defaults by [`Default`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneConfig {
    /// fewest objects (CLEVR 3)
    pub min_objects: usize,
    /// most objects (CLEVR 10)
    pub max_objects: usize,
    /// least surface-to-surface distance between objects, scene units (CLEVR 0.25)
    pub min_dist: f64,
    /// least offset along every camera direction, scene units (CLEVR 0.4)
    pub margin: f64,
    /// failed position draws for one object before the scene restarts (CLEVR 50)
    pub max_retries: usize,
    /// the camera's ground-plane directions
    pub directions: Directions,
    /// margin of the relation rule (CLEVR 0.2)
    pub relation_margin: f64,
}

impl Default for SceneConfig {
    fn default() -> Self {
        SceneConfig {
            min_objects: 3,
            max_objects: 10,
            min_dist: 0.25,
            margin: 0.4,
            max_retries: 50,
            directions: Directions::default(),
            relation_margin: 0.2,
        }
    }
}

/// A scene configuration that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error, miette::Diagnostic)]
#[diagnostic(code(hal::clevr::scene))]
pub enum SceneConfigError {
    /// object counts out of order or too many
    #[error("object counts must satisfy 1 ≤ min ({min}) ≤ max ({max}) ≤ {MAX_OBJECTS}")]
    Counts {
        /// min_objects
        min: usize,
        /// max_objects
        max: usize,
    },
    /// a distance that is negative or not finite
    #[error("`{name}` must be a finite number ≥ 0, found {value}")]
    Distance {
        /// which field
        name: &'static str,
        /// its value
        value: f64,
    },
    /// placement keeps failing
    #[error("could not place {objects} objects in {restarts} restarts; lower the counts, `min_dist` or `margin`")]
    Crowded {
        /// objects asked for
        objects: usize,
        /// restarts tried
        restarts: usize,
    },
}

/// Radius of CLEVR's two sizes (`properties.json`).
pub fn size_radius(s: Size) -> f64 {
    match s {
        Size::Large => 0.7,
        Size::Small => 0.35,
    }
}

/// How many whole-scene restarts are tried before giving up.
const MAX_RESTARTS: usize = 1000;

impl SceneConfig {
    fn validate(&self) -> Result<(), SceneConfigError> {
        if self.min_objects == 0 || self.min_objects > self.max_objects || self.max_objects > MAX_OBJECTS {
            return Err(SceneConfigError::Counts { min: self.min_objects, max: self.max_objects });
        }
        for (name, value) in
            [("min_dist", self.min_dist), ("margin", self.margin), ("relation_margin", self.relation_margin)]
        {
            if !value.is_finite() || value < 0.0 {
                return Err(SceneConfigError::Distance { name, value });
            }
        }
        Ok(())
    }

    /// Draw one scene.
    pub fn generate(&self, rng: &mut impl Rng) -> Result<Scene, SceneConfigError> {
        self.validate()?;
        let n = rng.random_range(self.min_objects..=self.max_objects);
        let objects = self.place(n, rng)?;
        let relationships = clevr_relationships(&objects, &self.directions, self.relation_margin);
        let scene = Scene { objects, relationships: Some(relationships), directions: Some(self.directions) };
        debug_assert!(scene.validate().is_ok());
        Ok(scene)
    }

    fn place(&self, n: usize, rng: &mut impl Rng) -> Result<Vec<Object>, SceneConfigError> {
        let dirs = [self.directions.left, -self.directions.left, -self.directions.behind, self.directions.behind];
        'restart: for _ in 0..MAX_RESTARTS {
            let mut objects: Vec<Object> = Vec::with_capacity(n);
            // (x, y, r) of the placed objects, r after the cube correction, as the reference keeps them
            let mut placed: Vec<(f64, f64, f64)> = Vec::with_capacity(n);
            for _ in 0..n {
                let size = *Size::ALL.choose(rng).expect("sizes");
                let mut r = size_radius(size);
                let mut tries = 0;
                let (x, y) = loop {
                    tries += 1;
                    if tries > self.max_retries {
                        continue 'restart;
                    }
                    let x = rng.random_range(-3.0..=3.0);
                    let y = rng.random_range(-3.0..=3.0);
                    let good = placed.iter().all(|&(xx, yy, rr)| {
                        let (dx, dy) = (x - xx, y - yy);
                        let dist = (dx * dx + dy * dy).sqrt();
                        dist - r - rr >= self.min_dist
                            && dirs.iter().all(|u| {
                                let m = dx * u.x + dy * u.y;
                                !(0.0 < m && m < self.margin)
                            })
                    });
                    if good {
                        break (x, y);
                    }
                };
                let shape = *Shape::ALL.choose(rng).expect("shapes");
                let color = *Color::ALL.choose(rng).expect("colors");
                if shape == Shape::Cube {
                    r /= std::f64::consts::SQRT_2;
                }
                let material = *Material::ALL.choose(rng).expect("materials");
                placed.push((x, y, r));
                objects.push(Object { color, shape, size, material, position: Point3::new(x, y, r) });
            }
            return Ok(objects);
        }
        Err(SceneConfigError::Crowded { objects: n, restarts: MAX_RESTARTS })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Relation;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn scenes_follow_the_placement_rules() {
        let cfg = SceneConfig::default();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut counts = [0usize; 11];
        for _ in 0..200 {
            let s = cfg.generate(&mut rng).unwrap();
            counts[s.len()] += 1;
            assert!((3..=10).contains(&s.len()));
            for (i, a) in s.objects.iter().enumerate() {
                assert!(a.position.x.abs() <= 3.0 && a.position.y.abs() <= 3.0);
                for b in &s.objects[..i] {
                    let d = a.position - b.position;
                    let planar = (d.x * d.x + d.y * d.y).sqrt();
                    assert!(planar - a.position.z - b.position.z >= 0.25 - 1e-12);
                    for u in [cfg.directions.left, cfg.directions.behind] {
                        let m = (d.x * u.x + d.y * u.y).abs();
                        assert!(m >= 0.4 || m == 0.0, "margin {m}");
                    }
                }
            }
            let rel = s.relationships.as_ref().unwrap();
            for &r in Relation::ALL {
                for i in 0..s.len() {
                    for &j in &rel.lists[r.index()][i] {
                        assert!(rel.lists[r.converse().index()][j].contains(&i));
                    }
                }
            }
        }
        assert!(counts[3] > 0 && counts[10] > 0, "{counts:?}");
    }

    #[test]
    fn same_seed_same_scene() {
        let cfg = SceneConfig::default();
        let a = cfg.generate(&mut ChaCha8Rng::seed_from_u64(3)).unwrap();
        let b = cfg.generate(&mut ChaCha8Rng::seed_from_u64(3)).unwrap();
        assert_eq!(a.to_json(), b.to_json());
    }

    #[test]
    fn bad_configs_are_refused() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let e = SceneConfig { min_objects: 5, max_objects: 2, ..Default::default() }.generate(&mut rng).unwrap_err();
        assert!(e.to_string().contains("min (5)"), "{e}");
        let e = SceneConfig { margin: f64::NAN, ..Default::default() }.generate(&mut rng).unwrap_err();
        assert!(e.to_string().contains("`margin`"), "{e}");
        let crowded = SceneConfig { min_objects: 30, max_objects: 30, ..Default::default() };
        assert!(matches!(crowded.generate(&mut rng), Err(SceneConfigError::Crowded { .. })));
    }
}
