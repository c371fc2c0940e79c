//! The relation graph: every attribute and every relation of a scene as bitsets.

use super::{AttrValue, Attribute, Relation, Scene};
use nalgebra::Vector3;
use std::fmt;

/// Most objects a scene may hold: one bit per object in an [`ObjSet`].
pub const MAX_OBJECTS: usize = 32;

/// A set of object indices, one bit per object.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default, PartialOrd, Ord)]
pub struct ObjSet(pub u32);

impl ObjSet {
    /// The empty set.
    pub const EMPTY: ObjSet = ObjSet(0);

    /// `{0, 1, …, n−1}`.
    pub fn first(n: usize) -> ObjSet {
        debug_assert!(n <= MAX_OBJECTS);
        ObjSet(if n >= 32 { u32::MAX } else { (1u32 << n) - 1 })
    }
    /// `{i}`.
    pub fn single(i: usize) -> ObjSet {
        ObjSet(1 << i)
    }
    /// Whether `i` is in the set.
    pub fn contains(self, i: usize) -> bool {
        self.0 >> i & 1 == 1
    }
    /// Number of members.
    pub fn len(self) -> usize {
        self.0.count_ones() as usize
    }
    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// The only member, when there is exactly one.
    pub fn only(self) -> Option<usize> {
        (self.0.count_ones() == 1).then(|| self.0.trailing_zeros() as usize)
    }
    /// Add `i`.
    pub fn insert(&mut self, i: usize) {
        self.0 |= 1 << i;
    }
    /// Remove `i`.
    pub fn without(self, i: usize) -> ObjSet {
        ObjSet(self.0 & !(1 << i))
    }
    /// Members in increasing order.
    pub fn iter(self) -> impl Iterator<Item = usize> {
        let mut bits = self.0;
        std::iter::from_fn(move || {
            (bits != 0).then(|| {
                let i = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                i
            })
        })
    }
}

impl std::ops::BitAnd for ObjSet {
    type Output = ObjSet;
    fn bitand(self, o: ObjSet) -> ObjSet {
        ObjSet(self.0 & o.0)
    }
}
impl std::ops::BitOr for ObjSet {
    type Output = ObjSet;
    fn bitor(self, o: ObjSet) -> ObjSet {
        ObjSet(self.0 | o.0)
    }
}

impl fmt::Debug for ObjSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_set().entries(self.iter()).finish()
    }
}

/// When object j stands in relation R to anchor i.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "rule", rename_all = "snake_case", deny_unknown_fields)]
pub enum RelationRule {
    /// CLEVR-Robot's rule: the cosine between unit(p_j − p_i) and R's axis
    /// (left −x, right +x, behind −y, front +y) exceeds `min_cos` and
    /// |p_j − p_i| < `max_dist`, on 3-D centre positions.
    Cone {
        /// cosine threshold (reference 0.6, about 53°)
        min_cos: f64,
        /// distance threshold in metres (reference 0.7)
        max_dist: f64,
    },
    /// CLEVR v1.0's rule: dot(p_j − p_i, u_R) > `margin`, with u_R the scene's
    /// camera directions ([`Directions`](crate::scene::Directions), CLEVR's defaults when the scene has none).
    Clevr {
        /// margin in scene units (CLEVR's default 0.2)
        margin: f64,
    },
}

impl Default for RelationRule {
    /// The CLEVR-Robot rule with the reference thresholds.
    fn default() -> Self {
        RelationRule::Cone { min_cos: 0.6, max_dist: 0.7 }
    }
}

impl RelationRule {
    /// CLEVR v1.0's rule with its default margin 0.2.
    pub fn clevr() -> Self {
        RelationRule::Clevr { margin: 0.2 }
    }
}

/// Index of attribute value `v` among all 15 values (size, colour, material, shape).
#[inline]
pub(crate) fn value_slot(v: AttrValue) -> usize {
    attr_offset(v.attribute()) + v.value_index()
}

#[inline]
pub(crate) fn attr_offset(a: Attribute) -> usize {
    match a {
        Attribute::Size => 0,
        Attribute::Color => 2,
        Attribute::Material => 10,
        Attribute::Shape => 12,
    }
}

/// Number of attribute value slots.
pub(crate) const VALUE_SLOTS: usize = 15;

/// A scene reduced to bitsets: for every attribute value the set of objects
/// that have it, and for every relation and anchor the set of related objects.
/// A `Copy` value of under a kilobyte; building one for five objects costs
/// well under a microsecond.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct RelationGraph {
    pub(crate) n: usize,
    pub(crate) values: [ObjSet; VALUE_SLOTS],
    pub(crate) attrs: [[u8; 4]; MAX_OBJECTS],
    pub(crate) rel: [[ObjSet; MAX_OBJECTS]; 4],
    /// for a transition (s, s′): the objects that moved in each direction
    /// ([`RelationGraph::transition`]); for a single scene, `None`
    pub(crate) moved: Option<[ObjSet; 4]>,
}

impl fmt::Debug for RelationGraph {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut d = f.debug_struct("RelationGraph");
        d.field("n", &self.n);
        for r in Relation::ALL {
            d.field(r.name(), &&self.rel[r.index()][..self.n]);
        }
        d.finish()
    }
}

impl RelationGraph {
    /// The graph of `scene` under `rule`; a `relationships` table given with
    /// the scene takes precedence over the rule.
    pub fn new(scene: &Scene, rule: &RelationRule) -> RelationGraph {
        let n = scene.objects.len();
        assert!(n <= MAX_OBJECTS, "a scene holds at most {MAX_OBJECTS} objects");
        let mut g = RelationGraph {
            n,
            values: [ObjSet::EMPTY; VALUE_SLOTS],
            attrs: [[0; 4]; MAX_OBJECTS],
            rel: [[ObjSet::EMPTY; MAX_OBJECTS]; 4],
            moved: None,
        };
        for (i, o) in scene.objects.iter().enumerate() {
            for (k, &a) in Attribute::ALL.iter().enumerate() {
                let v = o.value(a);
                g.values[value_slot(v)].insert(i);
                g.attrs[i][k] = v.value_index() as u8;
            }
        }
        if let Some(r) = &scene.relationships {
            for (k, lists) in r.lists.iter().enumerate() {
                for (i, js) in lists.iter().enumerate() {
                    for &j in js {
                        if j != i {
                            g.rel[k][i].insert(j);
                        }
                    }
                }
            }
            return g;
        }
        match *rule {
            RelationRule::Cone { min_cos, max_dist } => {
                for i in 0..n {
                    let pi = scene.objects[i].position;
                    for j in 0..n {
                        if i == j {
                            continue;
                        }
                        let d = scene.objects[j].position - pi;
                        let dist = d.norm();
                        if dist >= max_dist || dist.is_nan() || dist == 0.0 {
                            continue;
                        }
                        // cosines with the axes −x, +x, −y, +y
                        let cos = [-d.x / dist, d.x / dist, -d.y / dist, d.y / dist];
                        for (k, c) in cos.iter().enumerate() {
                            if *c > min_cos {
                                g.rel[k][i].insert(j);
                            }
                        }
                    }
                }
            }
            RelationRule::Clevr { margin } => {
                let dirs = scene.directions.unwrap_or_default();
                let axes: [Vector3<f64>; 4] = [dirs.left, -dirs.left, dirs.behind, -dirs.behind];
                for i in 0..n {
                    let pi = scene.objects[i].position;
                    for j in 0..n {
                        if i == j {
                            continue;
                        }
                        let d = scene.objects[j].position - pi;
                        for (k, u) in axes.iter().enumerate() {
                            if d.dot(u) > margin {
                                g.rel[k][i].insert(j);
                            }
                        }
                    }
                }
            }
        }
        g
    }

    /// The graph of a transition from `before` to `after`: the relations and
    /// values of `after`, and which objects moved in which direction
    /// between the two (the statements of `moved[R]`, "push the red ball
    /// left of where it was"). An object moved when its centre travelled
    /// more than `threshold` across the table (x and y; the environment's
    /// displacement and movement threshold); its direction is the one of the four whose
    /// axis is nearest the displacement's (under `rule`: −x, +x, −y, +y for
    /// the CLEVR-Robot cone, the scene's camera directions for CLEVR's), so
    /// a moved object moved in exactly one direction. Objects are matched
    /// by index.
    ///
    /// # Panics
    /// If the two scenes hold different numbers of objects.
    ///
    /// ```
    /// use hal::scene::{Relation, RelationGraph, RelationRule, Scene};
    /// let at = |x: f64| Scene::from_json(&format!(r#"{{"objects":[{{"color":"red","shape":"sphere","size":"large","material":"rubber","position":[{x},0,0.13]}}]}}"#)).unwrap();
    /// let g = RelationGraph::transition(&at(0.0), &at(-0.2), &RelationRule::default(), 0.05);
    /// assert!(g.moved(Relation::Left).unwrap().contains(0));
    /// assert!(g.moved(Relation::Right).unwrap().is_empty());
    /// assert_eq!(RelationGraph::new(&at(0.0), &RelationRule::default()).moved(Relation::Left), None);
    /// ```
    pub fn transition(before: &Scene, after: &Scene, rule: &RelationRule, threshold: f64) -> RelationGraph {
        Self::try_transition(before, after, rule, threshold).unwrap_or_else(|e| panic!("{e}"))
    }

    /// [`Self::transition`] of two scenes read from outside (files, Python):
    /// scenes of different sizes are an error, not a panic.
    pub fn try_transition(
        before: &Scene,
        after: &Scene,
        rule: &RelationRule,
        threshold: f64,
    ) -> Result<RelationGraph, TransitionError> {
        if before.objects.len() != after.objects.len() {
            return Err(TransitionError { before: before.objects.len(), after: after.objects.len() });
        }
        let mut g = RelationGraph::new(after, rule);
        let axes: [Vector3<f64>; 4] = match rule {
            RelationRule::Cone { .. } => [-Vector3::x(), Vector3::x(), -Vector3::y(), Vector3::y()],
            RelationRule::Clevr { .. } => {
                let dirs = after.directions.unwrap_or_default();
                [dirs.left, -dirs.left, dirs.behind, -dirs.behind]
            }
        };
        let mut moved = [ObjSet::EMPTY; 4];
        for (i, (a, b)) in before.objects.iter().zip(&after.objects).enumerate() {
            let mut d = b.position - a.position;
            d.z = 0.0;
            // a NaN displacement moved nowhere
            if d.norm().partial_cmp(&threshold) != Some(std::cmp::Ordering::Greater) {
                continue;
            }
            let dots = axes.map(|u| d.dot(&u) / u.norm().max(f64::MIN_POSITIVE));
            let best = (0..4).fold(0, |k, j| if dots[j] > dots[k] { j } else { k });
            moved[best].insert(i);
        }
        g.moved = Some(moved);
        Ok(g)
    }

    /// The objects that moved in direction `r`, for the graph of a
    /// transition ([`Self::transition`]); `None` for the graph of one scene.
    #[inline]
    pub fn moved(&self, r: Relation) -> Option<ObjSet> {
        self.moved.map(|m| m[r.index()])
    }

    /// Number of objects.
    #[inline]
    pub fn len(&self) -> usize {
        self.n
    }
    /// Whether the scene is empty.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
    /// Every object.
    #[inline]
    pub fn all(&self) -> ObjSet {
        ObjSet::first(self.n)
    }
    /// The objects that have value `v`.
    #[inline]
    pub fn with_value(&self, v: AttrValue) -> ObjSet {
        self.values[value_slot(v)]
    }
    /// The objects in relation `r` to `anchor` (e.g. left of it).
    #[inline]
    pub fn related(&self, r: Relation, anchor: usize) -> ObjSet {
        self.rel[r.index()][anchor]
    }
    /// Attribute `a` of object `i`.
    #[inline]
    pub fn value(&self, i: usize, a: Attribute) -> AttrValue {
        AttrValue::from_parts(a, self.attrs[i][a.index()] as usize).expect("stored index is valid")
    }
    /// The other objects that share attribute `a` with object `i`.
    #[inline]
    pub fn same(&self, a: Attribute, i: usize) -> ObjSet {
        let v = AttrValue::from_parts(a, self.attrs[i][a.index()] as usize).expect("valid");
        self.with_value(v).without(i)
    }
}

/// Two scenes that are no transition: they hold different numbers of objects
/// ([`RelationGraph::try_transition`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the scene before holds {before} objects and the scene after {after}: a transition keeps its objects")]
pub struct TransitionError {
    /// objects before
    pub before: usize,
    /// objects after
    pub after: usize,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Color, Object, Shape};
    use nalgebra::Point3;

    fn ball(c: Color, x: f64, y: f64) -> Object {
        Object::large_rubber(c, Shape::Sphere, Point3::new(x, y, 0.13))
    }

    #[test]
    fn cone_rule_thresholds() {
        let s = Scene::new(vec![
            ball(Color::Red, 0.0, 0.0),
            ball(Color::Blue, 0.5, 0.0),    // right, in range
            ball(Color::Green, 0.0, 0.69),  // front, just in range
            ball(Color::Cyan, -0.3, -0.3),  // 45°: cos 0.707 > 0.6 for both left and behind
            ball(Color::Purple, 0.75, 0.0), // right but too far
        ])
        .unwrap();
        let g = RelationGraph::new(&s, &RelationRule::default());
        assert_eq!(g.related(Relation::Right, 0), ObjSet::single(1));
        assert_eq!(g.related(Relation::Front, 0), ObjSet::single(2));
        assert_eq!(g.related(Relation::Left, 0), ObjSet::single(3));
        assert_eq!(g.related(Relation::Behind, 0), ObjSet::single(3));
        for r in Relation::ALL {
            for i in 0..5 {
                assert!(!g.related(*r, i).contains(i), "never related to itself");
            }
        }
    }

    #[test]
    fn clevr_rule_uses_margin() {
        let s = Scene::new(vec![ball(Color::Red, 0.0, 0.0), ball(Color::Blue, -1.0, -1.0)]).unwrap();
        let g = RelationGraph::new(&s, &RelationRule::clevr());
        // (−1,−1)·left = 0.656+0.754 > 0.2
        assert!(g.related(Relation::Left, 0).contains(1));
        assert!(g.related(Relation::Right, 1).contains(0));
        assert!(!g.related(Relation::Behind, 0).contains(1));
    }

    #[test]
    fn objset_ops() {
        let s = ObjSet::single(3) | ObjSet::single(5);
        assert_eq!(s.iter().collect::<Vec<_>>(), vec![3, 5]);
        assert_eq!(s.len(), 2);
        assert_eq!(s.only(), None);
        assert_eq!(ObjSet::single(4).only(), Some(4));
        assert_eq!(ObjSet::first(32).len(), 32);
    }
}
