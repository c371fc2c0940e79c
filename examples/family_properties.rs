//! Property tests of a family's semantics, with the strategies of
//! `hal::strategies`. Copy this file to check your own family:
//!
//! ```sh
//! cargo run --release --features proptest --example family_properties -- examples/custom.family
//! ```
//!
//! It checks, on arbitrary scenes of the family's setting, that
//! 1. every paraphrase of a meaning parses to that meaning (through the family's lexicon);
//! 2. a relation statement and its converse agree ("X left of Y" ⇔ "Y right of X") when both
//!    objects are unique;
//! 3. a statement and its negation never both hold;
//! 4. moving one object changes Ψ only as the two evaluators agree on.

use hal::family::Family;
use hal::program::{Node, Op, Program, Value};
use hal::scene::{RelationGraph, RelationRule};
use hal::strategies::{self, Setting};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::sync::Arc;

/// For `exist(F(relate[r](unique(G(scene)))))`, the converse statement
/// `exist(G(relate[r'](unique(F(scene)))))`; `None` for other programs.
fn converse(p: &Program) -> Option<Program> {
    let n = p.nodes();
    let root = n.last()?;
    if root.op != Op::Exist {
        return None;
    }
    // walk down: filters F, relate, unique, filters G, scene
    let filters = |mut i: usize| {
        let mut fs = vec![];
        while let Op::Filter(v) = n[i].op {
            fs.push(v);
            i = n[i].inputs[0] as usize;
        }
        (fs, i)
    };
    let (f, i) = filters(root.inputs[0] as usize);
    let Op::Relate(r) = n[i].op else { return None };
    let u = n[i].inputs[0] as usize;
    if n[u].op != Op::Unique {
        return None;
    }
    let (g, j) = filters(n[u].inputs[0] as usize);
    if n[j].op != Op::Scene {
        return None;
    }
    let mut nodes = vec![Node { op: Op::Scene, inputs: [0, 0] }];
    let chain = |nodes: &mut Vec<Node>, fs: &[hal::scene::AttrValue]| {
        for v in fs.iter().rev() {
            let k = (nodes.len() - 1) as u16;
            nodes.push(Node { op: Op::Filter(*v), inputs: [k, 0] });
        }
    };
    chain(&mut nodes, &f);
    let k = (nodes.len() - 1) as u16;
    nodes.push(Node { op: Op::Unique, inputs: [k, 0] });
    nodes.push(Node { op: Op::Relate(r.converse()), inputs: [k + 1, 0] });
    chain(&mut nodes, &g);
    let k = (nodes.len() - 1) as u16;
    nodes.push(Node { op: Op::Exist, inputs: [k, 0] });
    Program::from_nodes(nodes).ok()
}

/// Whether the subject and the anchor of a relation statement are unique in `g`.
fn both_unique(p: &Program, c: &Program, g: &RelationGraph) -> bool {
    let anchor_unique = |q: &Program| {
        let u = q.nodes().iter().position(|n| n.op == Op::Unique).expect("a relation statement");
        q.subprogram(u).eval(g).is_ok()
    };
    anchor_unique(p) && anchor_unique(c)
}

fn main() {
    let path = std::env::args().nth(1).unwrap_or_else(|| "examples/custom.family".into());
    let family = Family::resolve(&path).unwrap_or_else(|e| panic!("{:?}", miette::Report::new(e)));
    let set = Arc::new(family.instructions().expect("the family expands"));
    let setting = if family.templates.iter().any(|t| t.program_text.contains("filter_shape[cube]")) {
        Setting::Diverse
    } else {
        Setting::Standard
    };
    let rule = RelationRule::default();
    // one runner per property (a reused runner ran no cases for the later properties)
    let runner = || TestRunner::new(Config { cases: 512, failure_persistence: None, ..Config::default() });
    // how many cases checked a converse: a family of relation statements must check some
    let converses = std::sync::atomic::AtomicUsize::new(0);

    // 1. paraphrases mean the same
    let lexicon = family.lexicon.clone();
    let domain = family.domain.clone();
    let s2 = set.clone();
    runner()
        .run(&strategies::paraphrases(set.clone()), |(a, b)| {
            let pa = hal::lang::parse_with(&a, &lexicon).map_err(|e| TestCaseError::fail(format!("{a}: {e}")))?;
            let pb = hal::lang::parse_with(&b, &lexicon).map_err(|e| TestCaseError::fail(format!("{b}: {e}")))?;
            prop_assert_eq!(pa.simplify(&domain), pb.simplify(&domain), "{} / {}", a, b);
            prop_assert!(s2.find_meaning(&pa.simplify(&domain)).is_some());
            Ok(())
        })
        .expect("paraphrases mean the same");

    // 2. a relation and its converse agree; 3. a statement and its negation never both hold
    let s3 = set.clone();
    runner()
        .run(&(strategies::scene(setting), strategies::meaning(set.clone())), |(scene, m)| {
            let g = RelationGraph::new(&scene, &rule);
            let p = &s3.meanings()[m].program;
            if let Some(c) = converse(p) {
                if both_unique(p, &c, &g) {
                    converses.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    prop_assert_eq!(p.holds(&g), c.holds(&g), "{} against its converse {}", p, c);
                }
            }
            if p.output_type() == hal::program::Type::Bool {
                let not = Program::apply(Op::Not, &[p]).expect("a truth value");
                prop_assert!(!(p.holds(&g) && not.holds(&g)), "{} and its negation both hold", p);
            }
            Ok(())
        })
        .expect("converses agree and negations exclude");

    // 4. after moving one object, the evaluators still agree
    let s4 = set.clone();
    let moved = strategies::scene(setting).prop_flat_map(|s| strategies::moved(s, 0.2));
    runner()
        .run(&(moved, strategies::meaning(set.clone())), |(scene, m)| {
            let g = RelationGraph::new(&scene, &rule);
            let p = &s4.meanings()[m].program;
            prop_assert_eq!(p.holds(&g), p.eval_compiled(&g) == Some(Value::Bool(true)));
            Ok(())
        })
        .expect("the evaluators agree on moved scenes");

    let converses = converses.into_inner();
    let relations = set.meanings().iter().filter(|m| converse(&m.program).is_some()).count();
    assert!(relations == 0 || converses > 0, "no case checked a converse");
    println!(
        "ok: {} ({} texts, {} meanings): paraphrases, negations, moved scenes; {converses} converse checks",
        family.name,
        set.len(),
        set.meanings().len()
    );
}
