//! Property tests (DESIGN §5.12): parse ∘ render = id on canonical programs,
//! paraphrase invariance of the shipped families, Ψ invariances, relation
//! duality, compiled ≡ reference evaluation, the supervisor's achieved set,
//! the CLEVR JSON round trip, and set laws.

use hal::family::{Family, InstructionSet};
use hal::lang;
use hal::program::{CompiledSet, Op, Program, Value};
use hal::scene::{
    AttrValue, Attribute, Color, Material, ObjSet, Object, Relation, RelationGraph, RelationRule, Scene, Shape, Size,
};
use hal::supervisor::Supervisor;
use nalgebra::{Point3, Vector3};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::cell::RefCell;
use std::collections::BTreeSet;
use std::sync::OnceLock;

// ───────────────────────────── scenes ─────────────────────────────

/// Coordinates are multiples of 1/256 and translations multiples of 1/64, so
/// that translating a scene is exact in floating point (the relation rules
/// only look at differences, which then do not change by a single ulp).
const GRID: f64 = 256.0;

fn object() -> impl Strategy<Value = Object> {
    (
        prop::sample::select(Color::ALL),
        prop::sample::select(Shape::ALL),
        prop::sample::select(Size::ALL),
        prop::sample::select(Material::ALL),
        -154i32..=154,
        -77i32..=179,
    )
        .prop_map(|(color, shape, size, material, x, y)| Object {
            color,
            shape,
            size,
            material,
            position: Point3::new(x as f64 / GRID, y as f64 / GRID, 0.13),
        })
}

fn scene() -> impl Strategy<Value = Scene> {
    prop::collection::vec(object(), 1..=8).prop_map(|objs| Scene::new(objs).unwrap())
}

/// Scenes of the standard setting's kind: large rubber spheres in the five
/// standard colours (repetitions allowed, so `unique` can fail too).
fn standard_scene() -> impl Strategy<Value = Scene> {
    const COLORS: &[Color] = &[Color::Red, Color::Blue, Color::Green, Color::Purple, Color::Cyan];
    prop::collection::vec(
        (prop::sample::select(COLORS), -154i32..=154, -77i32..=179).prop_map(|(c, x, y)| {
            Object::large_rubber(c, Shape::Sphere, Point3::new(x as f64 / GRID, y as f64 / GRID, 0.13))
        }),
        1..=5,
    )
    .prop_map(|objs| Scene::new(objs).unwrap())
}

fn offset() -> impl Strategy<Value = Vector3<f64>> {
    (-64i32..=64, -64i32..=64, -16i32..=16)
        .prop_map(|(x, y, z)| Vector3::new(x as f64 / 64.0, y as f64 / 64.0, z as f64 / 64.0))
}

fn rules() -> [RelationRule; 2] {
    [RelationRule::default(), RelationRule::clevr()]
}

// ───────────────────── canonical programs (image of render) ─────────────────────

/// A set: filters in canonical order (at most one per attribute) over a base.
#[derive(Debug, Clone)]
struct SetSpec {
    filters: Vec<AttrValue>,
    base: Base,
}

#[derive(Debug, Clone)]
enum Base {
    Scene,
    Relate(Relation, Box<SetSpec>),
    Same(Attribute, Box<SetSpec>),
    Intersect(Relation, Box<SetSpec>, Relation, Box<SetSpec>),
}

#[derive(Debug, Clone)]
enum Root {
    Exist(SetSpec),
    Count(SetSpec),
    Query(Attribute, SetSpec),
    Equal(Attribute, SetSpec, SetSpec),
    CompareCount(Op, SetSpec, SetSpec),
    CountUnion(Vec<AttrValue>, SetSpec, SetSpec),
    /// goals `exist(filters(relate[r](unique(set))))`, left-nested `and`
    And(Vec<(Vec<AttrValue>, Relation, SetSpec)>),
}

fn filters() -> impl Strategy<Value = Vec<AttrValue>> {
    (
        prop::option::of(prop::sample::select(Size::ALL)),
        prop::option::of(prop::sample::select(Color::ALL)),
        prop::option::of(prop::sample::select(Material::ALL)),
        prop::option::of(prop::sample::select(Shape::ALL)),
    )
        .prop_map(|(z, c, m, s)| {
            let mut v = vec![];
            v.extend(z.map(AttrValue::Size));
            v.extend(c.map(AttrValue::Color));
            v.extend(m.map(AttrValue::Material));
            v.extend(s.map(AttrValue::Shape));
            v
        })
}

fn relation() -> impl Strategy<Value = Relation> {
    prop::sample::select(Relation::ALL)
}

fn attribute() -> impl Strategy<Value = Attribute> {
    prop::sample::select(Attribute::ALL)
}

/// A set of at most `hops` relation/same hops.
fn set_spec(hops: u32) -> BoxedStrategy<SetSpec> {
    let scene = filters().prop_map(|filters| SetSpec { filters, base: Base::Scene });
    if hops == 0 {
        return scene.boxed();
    }
    let inner = set_spec(hops - 1);
    prop_oneof![
        3 => scene,
        3 => (filters(), relation(), inner.clone()).prop_map(|(filters, r, s)| SetSpec {
            filters,
            base: Base::Relate(r, Box::new(s)),
        }),
        2 => (filters(), attribute(), inner.clone()).prop_map(|(filters, a, s)| SetSpec {
            filters,
            base: Base::Same(a, Box::new(s)),
        }),
        1 => (filters(), relation(), inner.clone(), relation(), inner).prop_map(
            |(filters, r1, s1, r2, s2)| SetSpec {
                filters,
                base: Base::Intersect(r1, Box::new(s1), r2, Box::new(s2)),
            }
        ),
    ]
    .boxed()
}

fn root_spec() -> impl Strategy<Value = Root> {
    let set = || set_spec(3);
    let small = || set_spec(2);
    prop_oneof![
        set().prop_map(Root::Exist),
        set().prop_map(Root::Count),
        (attribute(), set()).prop_map(|(a, s)| Root::Query(a, s)),
        (attribute(), small(), small()).prop_map(|(a, x, y)| Root::Equal(a, x, y)),
        (prop::sample::select(vec![Op::EqualInteger, Op::LessThan, Op::GreaterThan]), small(), small())
            .prop_map(|(op, x, y)| Root::CompareCount(op, x, y)),
        (filters(), small(), small()).prop_map(|(f, x, y)| Root::CountUnion(f, x, y)),
        prop::collection::vec((filters(), relation(), small()), 1..=3).prop_map(Root::And),
    ]
}

fn build_filters(mut p: Program, fs: &[AttrValue]) -> Program {
    for &v in fs {
        p = Program::apply(Op::Filter(v), &[&p]).unwrap();
    }
    p
}

fn unique(s: &SetSpec) -> Program {
    Program::apply(Op::Unique, &[&build_set(s)]).unwrap()
}

fn build_set(s: &SetSpec) -> Program {
    let base = match &s.base {
        Base::Scene => "scene".parse().unwrap(),
        Base::Relate(r, x) => Program::apply(Op::Relate(*r), &[&unique(x)]).unwrap(),
        Base::Same(a, x) => Program::apply(Op::Same(*a), &[&unique(x)]).unwrap(),
        Base::Intersect(r1, x, r2, y) => {
            let a = Program::apply(Op::Relate(*r1), &[&unique(x)]).unwrap();
            let b = Program::apply(Op::Relate(*r2), &[&unique(y)]).unwrap();
            Program::apply(Op::Intersect, &[&a, &b]).unwrap()
        }
    };
    build_filters(base, &s.filters)
}

fn build_root(r: &Root) -> Program {
    let ap = |op: Op, args: &[&Program]| Program::apply(op, args).unwrap();
    match r {
        Root::Exist(s) => ap(Op::Exist, &[&build_set(s)]),
        Root::Count(s) => ap(Op::Count, &[&build_set(s)]),
        Root::Query(a, s) => ap(Op::Query(*a), &[&unique(s)]),
        Root::Equal(a, x, y) => {
            ap(Op::Equal(*a), &[&ap(Op::Query(*a), &[&unique(x)]), &ap(Op::Query(*a), &[&unique(y)])])
        }
        Root::CompareCount(op, x, y) => ap(*op, &[&ap(Op::Count, &[&build_set(x)]), &ap(Op::Count, &[&build_set(y)])]),
        Root::CountUnion(f, x, y) => {
            let u = ap(Op::Union, &[&build_set(x), &build_set(y)]);
            ap(Op::Count, &[&build_filters(u, f)])
        }
        Root::And(goals) => {
            let goal = |(f, r, s): &(Vec<AttrValue>, Relation, SetSpec)| {
                let rel = ap(Op::Relate(*r), &[&unique(s)]);
                ap(Op::Exist, &[&build_filters(rel, f)])
            };
            let mut acc = goal(&goals[0]);
            for g in &goals[1..] {
                acc = ap(Op::And, &[&acc, &goal(g)]);
            }
            acc
        }
    }
}

/// Whether a set spec holds an intersection whose *first* anchor has its own
/// modifier: "both left of the cube behind the sphere and right of …" is
/// ambiguous (the inner anchor takes the `and`), so `render` refuses those
/// (see `render_refuses_or_round_trips`).
fn has_nested_first_anchor(s: &SetSpec) -> bool {
    match &s.base {
        Base::Scene => false,
        Base::Relate(_, x) | Base::Same(_, x) => has_nested_first_anchor(x),
        Base::Intersect(_, x, _, y) => {
            !matches!(x.base, Base::Scene) || has_nested_first_anchor(x) || has_nested_first_anchor(y)
        }
    }
}

fn root_has_nested_first_anchor(r: &Root) -> bool {
    let h = has_nested_first_anchor;
    match r {
        Root::Exist(s) | Root::Count(s) | Root::Query(_, s) => h(s),
        Root::Equal(_, x, y) | Root::CompareCount(_, x, y) | Root::CountUnion(_, x, y) => h(x) || h(y),
        Root::And(gs) => gs.iter().any(|g| h(&g.2)),
    }
}

/// Programs that `render` must express (and `parse` read back).
fn canonical_program() -> impl Strategy<Value = Program> {
    root_spec()
        .prop_filter("render refuses nested first anchors", |r| !root_has_nested_first_anchor(r))
        .prop_map(|r| build_root(&r))
}

/// The same shapes, nested first anchors of intersections included.
fn canonical_shaped_program() -> impl Strategy<Value = Program> {
    root_spec().prop_map(|r| build_root(&r))
}

// ───────────────────── general well-typed programs ─────────────────────

/// Any well-typed program of type `Objects` with at most `depth` levels.
fn any_set(depth: u32) -> BoxedStrategy<Program> {
    let leaf = Just("scene".parse::<Program>().unwrap()).boxed();
    if depth == 0 {
        return leaf;
    }
    let d = depth - 1;
    prop_oneof![
        2 => leaf,
        4 => (prop::sample::select(AttrValue::all().collect::<Vec<_>>()), any_set(d))
            .prop_map(|(v, s)| Program::apply(Op::Filter(v), &[&s]).unwrap()),
        2 => (relation(), any_set(d)).prop_map(|(r, s)| {
            let u = Program::apply(Op::Unique, &[&s]).unwrap();
            Program::apply(Op::Relate(r), &[&u]).unwrap()
        }),
        1 => (attribute(), any_set(d)).prop_map(|(a, s)| {
            let u = Program::apply(Op::Unique, &[&s]).unwrap();
            Program::apply(Op::Same(a), &[&u]).unwrap()
        }),
        1 => (prop::bool::ANY, any_set(d), any_set(d)).prop_map(|(union, a, b)| {
            let op = if union { Op::Union } else { Op::Intersect };
            Program::apply(op, &[&a, &b]).unwrap()
        }),
    ]
    .boxed()
}

fn any_bool(depth: u32) -> BoxedStrategy<Program> {
    let ap = |op: Op, args: &[&Program]| Program::apply(op, args).unwrap();
    let base = prop_oneof![
        any_set(3).prop_map(move |s| ap(Op::Exist, &[&s])),
        (attribute(), any_set(2), any_set(2)).prop_map(move |(a, x, y)| {
            let qx = ap(Op::Query(a), &[&ap(Op::Unique, &[&x])]);
            let qy = ap(Op::Query(a), &[&ap(Op::Unique, &[&y])]);
            ap(Op::Equal(a), &[&qx, &qy])
        }),
        (prop::sample::select(vec![Op::EqualInteger, Op::LessThan, Op::GreaterThan]), any_set(2), any_set(2))
            .prop_map(move |(op, x, y)| ap(op, &[&ap(Op::Count, &[&x]), &ap(Op::Count, &[&y])])),
    ]
    .boxed();
    if depth == 0 {
        return base;
    }
    prop_oneof![
        3 => base,
        1 => any_bool(depth - 1).prop_map(move |b| ap(Op::Not, &[&b])),
        1 => (prop::bool::ANY, any_bool(depth - 1), any_bool(depth - 1)).prop_map(
            move |(and, a, b)| ap(if and { Op::And } else { Op::Or }, &[&a, &b])
        ),
    ]
    .boxed()
}

/// Any well-typed program, of any output type.
fn any_program() -> impl Strategy<Value = Program> {
    let ap = |op: Op, args: &[&Program]| Program::apply(op, args).unwrap();
    prop_oneof![
        any_set(3),
        any_set(3).prop_map(move |s| ap(Op::Count, &[&s])),
        any_set(3).prop_map(move |s| ap(Op::Unique, &[&s])),
        (attribute(), any_set(3)).prop_map(move |(a, s)| ap(Op::Query(a), &[&ap(Op::Unique, &[&s])])),
        any_bool(2),
    ]
}

// ───────────────────── shared expensive fixtures ─────────────────────

fn family_set(name: &str) -> &'static (&'static Family, InstructionSet) {
    static STD: OnceLock<(&'static Family, InstructionSet)> = OnceLock::new();
    static DIV: OnceLock<(&'static Family, InstructionSet)> = OnceLock::new();
    let cell = match name {
        "clevr_standard" => &STD,
        "clevr_diverse" => &DIV,
        _ => unreachable!(),
    };
    cell.get_or_init(|| {
        let f = Family::shipped(name).unwrap();
        (f, f.instructions().unwrap())
    })
}

fn cfg(cases: u32) -> ProptestConfig {
    ProptestConfig { cases, ..ProptestConfig::default() }
}

// ───────────────────────────── properties ─────────────────────────────

proptest! {
    #![proptest_config(cfg(256))]

    /// parse ∘ render = id on canonical programs.
    #[test]
    fn parse_render_round_trip(p in canonical_program()) {
        let text = lang::render(&p).map_err(|e| TestCaseError::fail(format!("{p}: {e}")))?;
        let back = lang::parse(&text)
            .map_err(|e| TestCaseError::fail(format!("`{text}` does not parse: {e}")))?;
        prop_assert_eq!(back, p, "text: {}", text);
    }

    /// `render` never writes a sentence that reads back as another program:
    /// it refuses, or the sentence round-trips.
    #[test]
    fn render_refuses_or_round_trips(p in canonical_shaped_program()) {
        if let Ok(text) = lang::render(&p) {
            let back = lang::parse(&text)
                .map_err(|e| TestCaseError::fail(format!("`{text}` does not parse: {e}")))?;
            prop_assert_eq!(back, p, "text: {}", text);
        }
    }

    /// The pipeline text form round-trips too.
    #[test]
    fn display_from_str_round_trip(p in any_program()) {
        let text = p.to_string();
        let back: Program = text.parse().map_err(|e| TestCaseError::fail(format!("{text}: {e}")))?;
        prop_assert_eq!(back, p);
    }

    /// CLEVR JSON round trip.
    #[test]
    fn clevr_json_round_trip(p in any_program()) {
        let json = p.to_clevr_json().to_string();
        let back = Program::from_clevr_json(&json)
            .map_err(|e| TestCaseError::fail(format!("{json}: {e}")))?;
        prop_assert_eq!(back, p);
    }

    /// Paraphrase invariance (property form of tests/integration/families.rs).
    #[test]
    fn paraphrases_parse_to_their_meaning(std in any::<bool>(), k in any::<prop::sample::Index>()) {
        let (f, set) = family_set(if std { "clevr_standard" } else { "clevr_diverse" });
        let ins = &set.instructions()[k.index(set.len())];
        let want = &set.meanings()[ins.meaning].program;
        let got = lang::parse_with(&ins.text, &f.lexicon)
            .map_err(|e| TestCaseError::fail(format!("`{}`: {e}", ins.text)))?
            .simplify(&f.domain);
        prop_assert_eq!(&got, want, "text: {}", ins.text);
    }

    /// Ψ does not change when every object moves by the same vector.
    #[test]
    fn psi_is_translation_invariant(
        s in scene(),
        off in offset(),
        ps in prop::collection::vec(any_bool(2), 1..8),
        canon in prop::collection::vec(canonical_program(), 1..4),
    ) {
        let t = s.translated(off);
        for rule in rules() {
            let (g, h) = (RelationGraph::new(&s, &rule), RelationGraph::new(&t, &rule));
            for p in ps.iter().chain(&canon) {
                prop_assert_eq!(p.holds(&g), p.holds(&h), "{} under {:?}", p, rule);
                prop_assert_eq!(p.eval(&g), p.eval(&h), "{} under {:?}", p, rule);
            }
        }
    }

    /// j is right of i ⇔ i is left of j (and behind/front); never self-related.
    #[test]
    fn relations_are_dual_and_irreflexive(s in scene()) {
        for rule in rules() {
            let g = RelationGraph::new(&s, &rule);
            for &r in Relation::ALL {
                for i in 0..s.len() {
                    prop_assert!(!g.related(r, i).contains(i), "{i} {r} itself");
                    for j in 0..s.len() {
                        prop_assert_eq!(
                            g.related(r, i).contains(j),
                            g.related(r.converse(), j).contains(i),
                            "{} {} {} under {:?}", j, r, i, rule
                        );
                    }
                }
            }
        }
    }

    /// The compiled evaluator agrees with the reference one.
    #[test]
    fn compiled_equals_reference(
        s in scene(),
        p in prop_oneof![any_program(), canonical_program()],
    ) {
        for rule in rules() {
            let g = RelationGraph::new(&s, &rule);
            prop_assert_eq!(p.eval(&g).ok(), p.eval_compiled(&g), "{}", p);
        }
    }

    /// A CompiledSet of many programs: sharing must not mix them up.
    #[test]
    fn compiled_set_keeps_programs_apart(
        scenes in prop::collection::vec(scene(), 1..4),
        ps in prop::collection::vec(prop_oneof![any_program(), canonical_program()], 1..40),
    ) {
        let mut set = CompiledSet::new();
        let ids: Vec<usize> = ps.iter().map(|p| set.add(p)).collect();
        prop_assert_eq!(set.len(), ps.len());
        let mut ev = set.evaluation();
        for s in &scenes {
            let g = RelationGraph::new(s, &RelationRule::default());
            set.run(&g, &mut ev);
            for (p, &id) in ps.iter().zip(&ids) {
                prop_assert_eq!(ev.value(id), p.eval(&g).ok(), "{}", p);
                prop_assert_eq!(ev.holds(id), p.holds(&g), "{}", p);
            }
        }
    }

    /// count ≥ 1 ⇔ exist, for any set (including sets without an answer).
    #[test]
    fn count_positive_iff_exist(s in scene(), set in any_set(3)) {
        let g = RelationGraph::new(&s, &RelationRule::default());
        let count = Program::apply(Op::Count, &[&set]).unwrap().eval(&g);
        let exist = Program::apply(Op::Exist, &[&set]).unwrap().eval(&g);
        match (count, exist) {
            (Ok(Value::Int(n)), Ok(Value::Bool(b))) => prop_assert_eq!(n >= 1, b),
            (Err(a), Err(b)) => prop_assert_eq!(a, b),
            (c, e) => prop_assert!(false, "count {:?} but exist {:?}", c, e),
        }
    }

    /// union / intersect are set union / intersection of their arms' values.
    #[test]
    fn union_intersect_are_set_operations(s in scene(), a in any_set(2), b in any_set(2)) {
        let g = RelationGraph::new(&s, &RelationRule::default());
        let members = |p: &Program| match p.eval(&g) {
            Ok(Value::Objects(o)) => Ok(o.iter().collect::<BTreeSet<usize>>()),
            Ok(v) => panic!("not a set: {v:?}"),
            Err(e) => Err(e),
        };
        let u = Program::apply(Op::Union, &[&a, &b]).unwrap();
        let i = Program::apply(Op::Intersect, &[&a, &b]).unwrap();
        match (members(&a), members(&b)) {
            (Ok(x), Ok(y)) => {
                prop_assert_eq!(members(&u).unwrap(), x.union(&y).copied().collect::<BTreeSet<_>>());
                prop_assert_eq!(members(&i).unwrap(), x.intersection(&y).copied().collect::<BTreeSet<_>>());
            }
            _ => {
                prop_assert!(members(&u).is_err());
                prop_assert!(members(&i).is_err());
            }
        }
    }

    /// ObjSet's operations are set semantics.
    #[test]
    fn objset_is_a_set(a in any::<u32>(), b in any::<u32>(), k in 0usize..32) {
        let (x, y) = (ObjSet(a), ObjSet(b));
        let sx: BTreeSet<usize> = x.iter().collect();
        let sy: BTreeSet<usize> = y.iter().collect();
        prop_assert_eq!(sx.len(), x.len());
        prop_assert_eq!(x.is_empty(), sx.is_empty());
        prop_assert_eq!((x | y).iter().collect::<BTreeSet<_>>(), sx.union(&sy).copied().collect());
        prop_assert_eq!((x & y).iter().collect::<BTreeSet<_>>(), sx.intersection(&sy).copied().collect());
        prop_assert_eq!(x.contains(k), sx.contains(&k));
        let mut without = sx.clone();
        without.remove(&k);
        prop_assert_eq!(x.without(k).iter().collect::<BTreeSet<_>>(), without);
        let mut with = sx.clone();
        with.insert(k);
        let mut z = x;
        z.insert(k);
        prop_assert_eq!(z.iter().collect::<BTreeSet<_>>(), with);
        prop_assert_eq!(x.only(), (sx.len() == 1).then(|| *sx.iter().next().unwrap()));
        prop_assert!(x.iter().collect::<Vec<_>>().windows(2).all(|w| w[0] < w[1]));
    }
}

/// V_t = {m : ¬Ψ(s0, m) ∧ Ψ(s1, m)} over the standard family.
#[test]
fn supervisor_step_is_the_achieved_set() {
    let (_, set) = family_set("clevr_standard");
    let sup = RefCell::new(Supervisor::new(set.clone(), RelationRule::default()));
    let mut runner = TestRunner::new(Config::with_cases(128));
    let pair = prop_oneof![
        (standard_scene(), standard_scene()),
        (scene(), scene()),
        // a small move of one object: the common case in an episode
        (standard_scene(), 0usize..5, offset()).prop_map(|(s, k, d)| {
            let mut t = s.clone();
            let k = k % t.len();
            t.objects[k].position += d * 0.25;
            (s, t)
        }),
    ];
    runner
        .run(&pair, |(s0, s1)| {
            let mut sup = sup.borrow_mut();
            let (g0, g1) = (sup.graph(&s0), sup.graph(&s1));
            sup.reset(&g0);
            let got: Vec<usize> = sup.step(&g1).iter().collect();
            let want: Vec<usize> = set
                .meanings()
                .iter()
                .enumerate()
                .filter(|(_, m)| !m.program.holds(&g0) && m.program.holds(&g1))
                .map(|(i, _)| i)
                .collect();
            prop_assert_eq!(got, want);
            // and the truth after the step is Ψ(s1, ·)
            let truth: Vec<usize> = sup.truth().iter().collect();
            let want_truth: Vec<usize> =
                set.meanings().iter().enumerate().filter(|(_, m)| m.program.holds(&g1)).map(|(i, _)| i).collect();
            prop_assert_eq!(truth, want_truth);
            Ok(())
        })
        .unwrap();
}

/// Found by `render_refuses_or_round_trips`: `render` used to write
/// "Are there any things that are both left of the cube behind the sphere and
/// right of the cylinder?" for the first program below; the grammar gives
/// "cube" the modifier "behind the sphere and right of the cylinder" (the
/// inner noun phrase takes the `and`), so the sentence parsed, without error,
/// to a different program. `render` must refuse it (or say it unambiguously).
#[test]
fn intersect_with_modified_first_anchor_is_not_misrendered() {
    for text in [
        "intersect(scene | filter_shape[sphere] | unique | relate[behind] | filter_shape[cube] | unique | relate[left], \
         scene | filter_shape[cylinder] | unique | relate[right]) | exist",
        "intersect(scene | filter_shape[sphere] | unique | same_color | filter_shape[cube] | unique | relate[left], \
         scene | filter_shape[cylinder] | unique | relate[right]) | count",
    ] {
        let p: Program = text.parse().unwrap();
        if let Ok(sentence) = lang::render(&p) {
            assert_eq!(lang::parse(&sentence).unwrap(), p, "sentence: {sentence}");
        }
    }
}
