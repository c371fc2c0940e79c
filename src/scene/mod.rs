//! Scenes: objects with enum attributes and 3-D centre positions, and the
//! relation graph that Ψ and Ω are evaluated over.
//!
//! A [`Scene`] is plain data (it is what the JSON scene files hold); a
//! [`RelationGraph`] is derived from it by a [`RelationRule`] and stores every
//! attribute and relation as a bitset over object indices ([`ObjSet`]), so that
//! filtering is one `AND` and relating is one table look-up.
//!
//! ```
//! use hal::scene::{Scene, RelationGraph, RelationRule, Relation};
//! let scene = Scene::from_json(r#"{"objects":[
//!   {"color":"red","shape":"sphere","size":"large","material":"rubber","position":[0.0,0.0,0.13]},
//!   {"color":"blue","shape":"sphere","size":"large","material":"rubber","position":[0.3,0.0,0.13]}]}"#).unwrap();
//! let g = RelationGraph::new(&scene, &RelationRule::default());
//! assert!(g.related(Relation::Right, 0).contains(1)); // blue is right of red
//! ```

mod attr;
pub mod generate;
pub(crate) mod graph;
mod json;
mod sizes;

pub(crate) use attr::nearest;
pub use attr::{AttrValue, Attribute, Color, Material, Relation, Shape, Size, UnknownValue};
pub use graph::{ObjSet, RelationGraph, RelationRule, TransitionError, MAX_OBJECTS};
pub use json::SceneError;
pub use sizes::ShapeSizes;

use nalgebra::{Point3, Vector3};

/// One object of a scene.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Object {
    /// colour
    pub color: Color,
    /// shape
    pub shape: Shape,
    /// size
    pub size: Size,
    /// material
    pub material: Material,
    /// centre of mass, table frame (metres; left = −x, behind = −y, up = +z)
    pub position: Point3<f64>,
}

impl Object {
    /// The value of one attribute of this object.
    pub fn value(&self, a: Attribute) -> AttrValue {
        match a {
            Attribute::Size => AttrValue::Size(self.size),
            Attribute::Color => AttrValue::Color(self.color),
            Attribute::Material => AttrValue::Material(self.material),
            Attribute::Shape => AttrValue::Shape(self.shape),
        }
    }

    /// Whether the object has attribute value `v`.
    pub fn has(&self, v: AttrValue) -> bool {
        self.value(v.attribute()) == v
    }

    /// A large rubber object, the kind of every CLEVR-Robot object.
    pub fn large_rubber(color: Color, shape: Shape, position: Point3<f64>) -> Object {
        Object { color, shape, size: Size::Large, material: Material::Rubber, position }
    }
}

/// For each relation, for each object i, the objects in that relation to i
/// (CLEVR's `relationships`: `relationships["left"][i]` lists the objects left of i).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Relationships {
    /// per relation (in [`Relation::ALL`] order), per anchor object, the related objects
    pub lists: [Vec<Vec<usize>>; 4],
}

/// The camera's unit direction vectors (CLEVR's `directions`), used by
/// [`RelationRule::Clevr`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Directions {
    /// direction of "left"; right is its negation
    pub left: Vector3<f64>,
    /// direction of "behind"; front is its negation
    pub behind: Vector3<f64>,
}

impl Default for Directions {
    /// CLEVR v1.0's default camera directions.
    fn default() -> Self {
        Directions {
            left: Vector3::new(-0.6563112735748291, -0.7544902563095093, 0.0),
            behind: Vector3::new(-0.754490315914154, 0.6563112735748291, 0.0),
        }
    }
}

/// A scene: a list of objects, plus optionally the relation graph or camera
/// directions given by a CLEVR scene file.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Scene {
    /// the objects, indexed 0..n
    pub objects: Vec<Object>,
    /// a relation graph given with the scene; when present it *is* the graph
    #[serde(skip_serializing_if = "Option::is_none")]
    pub relationships: Option<Relationships>,
    /// camera directions given with the scene (for the CLEVR relation rule)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub directions: Option<Directions>,
}

impl Scene {
    /// A scene of these objects. Fails when there are more than
    /// [`MAX_OBJECTS`] objects or a coordinate is not finite.
    pub fn new(objects: Vec<Object>) -> Result<Scene, SceneError> {
        let scene = Scene { objects, relationships: None, directions: None };
        scene.validate()?;
        Ok(scene)
    }

    /// Number of objects.
    pub fn len(&self) -> usize {
        self.objects.len()
    }

    /// Whether the scene has no objects.
    pub fn is_empty(&self) -> bool {
        self.objects.is_empty()
    }

    /// Check the invariants every evaluator relies on.
    pub fn validate(&self) -> Result<(), SceneError> {
        if self.objects.len() > MAX_OBJECTS {
            return Err(SceneError::plain(format!(
                "a scene holds at most {MAX_OBJECTS} objects, this one has {}",
                self.objects.len()
            )));
        }
        for (i, o) in self.objects.iter().enumerate() {
            if let Some(c) = o.position.iter().find(|c| !c.is_finite()) {
                return Err(SceneError::plain(format!("object {i}: coordinate {c} is not finite")));
            }
        }
        if let Some(r) = &self.relationships {
            for (k, lists) in r.lists.iter().enumerate() {
                if lists.len() != self.objects.len() {
                    return Err(SceneError::plain(format!(
                        "relationships[\"{}\"] has {} entries but the scene has {} objects",
                        Relation::ALL[k],
                        lists.len(),
                        self.objects.len()
                    )));
                }
                if let Some(j) = lists.iter().flatten().find(|&&j| j >= self.objects.len()) {
                    return Err(SceneError::plain(format!(
                        "relationships[\"{}\"] names object {j}, but the scene has {} objects",
                        Relation::ALL[k],
                        self.objects.len()
                    )));
                }
            }
        }
        Ok(())
    }

    /// The same scene with every object moved by `offset` (a given
    /// `relationships` table is kept: translation does not change it).
    pub fn translated(&self, offset: Vector3<f64>) -> Scene {
        let mut s = self.clone();
        for o in &mut s.objects {
            o.position += offset;
        }
        s
    }
}
