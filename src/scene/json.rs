//! Scene JSON: our form (`position`) and CLEVR's (`3d_coords`, optional
//! `relationships` and `directions`), with located errors.

use super::{Directions, Object, Relation, Relationships, Scene};
use miette::{NamedSource, SourceSpan};
use nalgebra::{Point3, Vector3};
use std::collections::BTreeMap;

/// A scene file that cannot be read: what is wrong, and where.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[error("invalid scene: {message}")]
#[diagnostic(code(hal::scene))]
pub struct SceneError {
    /// What is wrong.
    pub message: String,
    #[source_code]
    src: NamedSource<String>,
    #[label("{label}")]
    span: Option<SourceSpan>,
    label: String,
    #[help]
    help: Option<String>,
}

impl SceneError {
    /// An error without a source location (scenes built in code).
    pub(crate) fn plain(message: String) -> SceneError {
        SceneError {
            message,
            src: NamedSource::new("scene", String::new()),
            span: None,
            label: String::new(),
            help: None,
        }
    }

    /// Where the error is: (line, column), both 1-based, when known.
    pub fn line_col(&self) -> Option<(usize, usize)> {
        let off = self.span?.offset();
        let text = self.src.inner();
        let before = &text[..off.min(text.len())];
        let line = before.matches('\n').count() + 1;
        let col = before.len() - before.rfind('\n').map_or(0, |p| p + 1) + 1;
        Some((line, col))
    }
}

#[derive(serde::Deserialize)]
struct RawScene {
    objects: Vec<RawObject>,
    #[serde(default)]
    relationships: Option<BTreeMap<String, Vec<Vec<usize>>>>,
    #[serde(default)]
    directions: Option<BTreeMap<String, [f64; 3]>>,
}

#[derive(serde::Deserialize)]
struct RawObject {
    color: super::Color,
    shape: super::Shape,
    size: super::Size,
    material: super::Material,
    #[serde(alias = "3d_coords")]
    position: [f64; 3],
}

/// Byte offset of a 1-based (line, column) in `text`, on a char boundary.
fn offset_of(text: &str, line: usize, col: usize) -> usize {
    let start: usize = text.split_inclusive('\n').take(line.saturating_sub(1)).map(str::len).sum();
    floor_boundary(text, start + col.saturating_sub(1))
}

fn floor_boundary(text: &str, mut i: usize) -> usize {
    i = i.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// The span of the JSON token that ends at (or starts at) `off`.
fn token_span(text: &str, off: usize) -> SourceSpan {
    let off = floor_boundary(text, off);
    let b = text.as_bytes();
    if off < b.len() && b[off] == b'"' && off > 0 {
        // serde points at the closing quote of a string value
        if let Some(open) = text[..off].rfind('"') {
            return (open, off + 1 - open).into();
        }
    }
    if off > 0 && off <= b.len() && b[off - 1] == b'"' {
        // a string that just ended: back up to its opening quote
        if let Some(open) = text[..floor_boundary(text, off - 1)].rfind('"') {
            return (open, off - open).into();
        }
    }
    let mut start = off.min(b.len());
    while start > 0 && (b[start - 1].is_ascii_alphanumeric() || b"+-.".contains(&b[start - 1])) {
        start -= 1;
    }
    let mut end = off.min(b.len());
    while end < b.len() && (b[end].is_ascii_alphanumeric() || b"+-.".contains(&b[end])) {
        end += 1;
    }
    (start, (end - start).max(1).min(b.len().saturating_sub(start))).into()
}

impl Scene {
    /// Parse a scene from JSON text (see the module docs for the forms).
    pub fn from_json(text: &str) -> Result<Scene, SceneError> {
        Scene::from_json_named("scene.json", text)
    }

    /// Parse a scene from JSON text; `name` labels errors (a file name, or `file:line`).
    pub fn from_json_named(name: &str, text: &str) -> Result<Scene, SceneError> {
        let src = || NamedSource::new(name, text.to_string());
        let raw: RawScene = serde_json::from_str(text).map_err(|e| {
            let off = offset_of(text, e.line(), e.column());
            let msg = e.to_string();
            // serde_json appends " at line L column C"; the label shows that.
            let message = msg.rsplit_once(" at line ").map_or(msg.as_str(), |p| p.0).to_string();
            let help = (message.starts_with("expected value") || message.contains("out of range"))
                .then(|| "coordinates must be finite JSON numbers (JSON has no NaN or Infinity)".to_string());
            SceneError { label: "here".into(), span: Some(token_span(text, off)), src: src(), message, help }
        })?;
        let mut objects = Vec::with_capacity(raw.objects.len());
        for o in raw.objects {
            objects.push(Object {
                color: o.color,
                shape: o.shape,
                size: o.size,
                material: o.material,
                position: Point3::from(o.position),
            });
        }
        let n = objects.len();
        let relationships = match raw.relationships {
            None => None,
            Some(map) => {
                let mut lists: [Vec<Vec<usize>>; 4] = Default::default();
                for (k, v) in map {
                    let r: Relation = k.parse().map_err(|e: super::UnknownValue| {
                        let at = text.find(&format!("\"{k}\"")).unwrap_or(0);
                        SceneError {
                            message: e.to_string(),
                            src: src(),
                            span: Some((at, k.len() + 2).into()),
                            label: "in `relationships`".into(),
                            help: Some("relations are left, right, behind, front".into()),
                        }
                    })?;
                    lists[r.index()] = v;
                }
                for (k, l) in lists.iter_mut().enumerate() {
                    if l.is_empty() && n > 0 {
                        return Err(SceneError {
                            message: format!("`relationships` has no entry for `{}`", Relation::ALL[k]),
                            src: src(),
                            span: text.find("\"relationships\"").map(|a| (a, 15).into()),
                            label: "here".into(),
                            help: None,
                        });
                    }
                }
                Some(Relationships { lists })
            }
        };
        let directions = raw.directions.map(|d| {
            let get = |k: &str, def: Vector3<f64>| d.get(k).map_or(def, |v| Vector3::from(*v));
            let def = Directions::default();
            Directions { left: get("left", def.left), behind: get("behind", def.behind) }
        });
        let scene = Scene { objects, relationships, directions };
        scene.validate().map_err(|mut e| {
            e.src = src();
            e
        })?;
        Ok(scene)
    }

    /// Serialise to our JSON form, with CLEVR's `relationships` and `directions`
    /// when present: everything [`Scene::from_json`] reads, so that it reads back equal.
    pub fn to_json(&self) -> String {
        #[derive(serde::Serialize)]
        struct O<'a> {
            color: &'a str,
            shape: &'a str,
            size: &'a str,
            material: &'a str,
            position: [f64; 3],
        }
        let objects: Vec<O> = self
            .objects
            .iter()
            .map(|o| O {
                color: o.color.name(),
                shape: o.shape.name(),
                size: o.size.name(),
                material: o.material.name(),
                position: [o.position.x, o.position.y, o.position.z],
            })
            .collect();
        let mut v = serde_json::json!({ "objects": objects });
        if let Some(r) = &self.relationships {
            let m: BTreeMap<&str, &Vec<Vec<usize>>> =
                Relation::ALL.iter().map(|r2| (r2.name(), &r.lists[r2.index()])).collect();
            v["relationships"] = serde_json::to_value(m).expect("serialisable");
        }
        if let Some(d) = &self.directions {
            // CLEVR writes all six; `from_json` reads `left` and `behind`
            let xyz = |v: Vector3<f64>| [v.x, v.y, v.z];
            v["directions"] = serde_json::json!({
                "left": xyz(d.left),
                "right": xyz(-d.left),
                "behind": xyz(d.behind),
                "front": xyz(-d.behind),
            });
        }
        v.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn to_json_keeps_everything_from_json_reads() {
        let text = r#"{"objects":[
            {"color":"red","shape":"sphere","size":"large","material":"rubber","3d_coords":[0.1,-0.2,0.13]},
            {"color":"cyan","shape":"cube","size":"small","material":"metal","3d_coords":[1e-3,0.7000000000000001,0.35]}],
            "relationships":{"left":[[1],[]],"right":[[],[0]],"behind":[[],[0]],"front":[[1],[]]},
            "directions":{"left":[-0.6,-0.8,0.0],"behind":[-0.8,0.6,0.1],"above":[0,0,1]}}"#;
        let a = Scene::from_json(text).unwrap();
        assert!(a.relationships.is_some() && a.directions.is_some());
        let b = Scene::from_json(&a.to_json()).unwrap();
        assert_eq!(a, b);
        assert_eq!(b.directions.unwrap().left, Vector3::new(-0.6, -0.8, 0.0));
        // and without the optional parts
        let plain = Scene { relationships: None, directions: None, ..a.clone() };
        assert_eq!(Scene::from_json(&plain.to_json()).unwrap(), plain);
        let dirs_only = Scene { relationships: None, ..a };
        assert_eq!(Scene::from_json(&dirs_only.to_json()).unwrap(), dirs_only);
    }

    #[test]
    fn reads_both_forms() {
        let ours = r#"{"objects":[{"color":"red","shape":"sphere","size":"large","material":"rubber","position":[0.1,0.2,0.13]}]}"#;
        let clevr = r#"{"image_index":0,"objects":[{"color":"red","shape":"sphere","size":"large","material":"rubber","3d_coords":[0.1,0.2,0.13],"rotation":3.0,"pixel_coords":[1,2,3]}],
            "relationships":{"left":[[]],"right":[[]],"behind":[[]],"front":[[]]}}"#;
        let a = Scene::from_json(ours).unwrap();
        let b = Scene::from_json(clevr).unwrap();
        assert_eq!(a.objects, b.objects);
        assert!(b.relationships.is_some());
        let again = Scene::from_json(&b.to_json()).unwrap();
        assert_eq!(again, b);
    }

    #[test]
    fn locates_unknown_color() {
        let text = "{\"objects\":[\n {\"color\":\"reed\",\"shape\":\"sphere\",\"size\":\"large\",\"material\":\"rubber\",\"position\":[0,0,0]}]}";
        let e = Scene::from_json(text).unwrap_err();
        assert!(e.message.contains("unknown color `reed`"), "{}", e.message);
        assert_eq!(e.line_col(), Some((2, 11)));
    }
}
