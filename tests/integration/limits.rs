//! No input crashes the language core: self-reference, nesting, length and
//! shared sub-programs past every limit are refused with located errors, and
//! deep programs that are within the limits print, evaluate and compile
//! without recursion. (The tests run on the test harness's 2 MiB threads.)

use hal::family::Family;
use hal::lang::{self, Problem, MAX_NESTING};
use hal::program::{CompiledSet, Program, ProgramError};
use hal::scene::{RelationGraph, RelationRule, Scene};

const SCENE: &str = r#"{"objects":[
 {"color":"red","shape":"sphere","size":"large","material":"rubber","position":[0,0,0]},
 {"color":"blue","shape":"cube","size":"small","material":"metal","position":[1,0,0]}]}"#;

fn graph() -> RelationGraph {
    RelationGraph::new(&Scene::from_json(SCENE).unwrap(), &RelationRule::default())
}

fn at(text: &str, span: (usize, usize)) -> &str {
    &text[span.0..span.1]
}

#[test]
fn it_inside_the_introduction_is_an_error_not_a_stack_overflow() {
    for text in [
        "There is a ball left of it; are there any cubes right of it?",
        "There is a ball left of it; are there any cubes?",
        "There is a ball that is the same color as it; what size is it?",
    ] {
        let e = lang::parse(text).expect_err(text);
        assert_eq!(e.problems.len(), 1, "{text}: one problem, reported once: {:?}", e.problems);
        let Problem::ItInIntro { span } = e.problems[0] else { panic!("{text}: {:?}", e.problems) };
        assert_eq!(at(text, span), "it");
        assert!(span.1 <= text.find(';').unwrap(), "{text}: points into the introduction");
        assert!(e.to_string().contains("refers to the introduction itself"), "{e}");
    }
    // an introduction whose words are wrong is checked even when no `it` uses it
    let e = lang::parse("There is a crimsn ball; are there any cubes?").unwrap_err();
    assert!(matches!(&e.problems[..], [Problem::UnknownWord { word, .. }] if word == "crimsn"), "{:?}", e.problems);
}

#[test]
fn nesting_up_to_the_limit_parses_and_past_it_is_located() {
    let nested = |n: usize| format!("Are there any cubes {}?", "left of the sphere ".repeat(n));
    let p = lang::parse(&nested(MAX_NESTING - 1)).expect("nesting at the limit parses");
    assert_eq!(p.nodes().iter().filter(|n| n.op == hal::program::Op::Unique).count(), MAX_NESTING - 1);
    for n in [MAX_NESTING, 1000, 100_000] {
        let text = nested(n);
        let e = lang::parse(&text).expect_err("too deep");
        let Problem::TooDeep { span } = e.problems[0] else { panic!("{n}: {:?}", e.problems) };
        assert!(["sphere", "the", "left", "of"].contains(&at(&text, span)), "{n}: points at a word: {span:?}");
        assert!(e.to_string().starts_with(&format!("nesting deeper than {MAX_NESTING}")), "{e}");
    }
    // the exact limit: the 33rd noun phrase is the first one refused
    let text = nested(MAX_NESTING);
    let Problem::TooDeep { span } = lang::parse(&text).unwrap_err().problems[0] else { unreachable!() };
    assert_eq!(span.0, text.rfind("sphere").unwrap(), "the innermost noun phrase, past the limit");
}

#[test]
fn long_conjunctions_are_refused_when_their_program_outgrows_the_indices() {
    let goal = "push the red ball left of the blue ball";
    let ok = vec![goal; 100].join(", and ");
    let p = lang::parse(&ok).expect("100 goals");
    assert!(p.depth() > 100);
    let text = vec![goal; 20_000].join(", and ");
    let e = lang::parse(&text).expect_err("20 000 goals");
    let Problem::TooLarge { span } = e.problems[0] else { panic!("{:?}", &e.problems[..1]) };
    assert!(at(&text, span).starts_with("red ball"), "points at the goal that overflowed: {span:?}");
    assert!(e.to_string().contains("more than 65535 operations"), "{e}");
}

#[test]
fn deep_programs_print_evaluate_and_compile_without_recursion() {
    // 30 000 hops: relate(unique(relate(unique(…)))), 60 001 nodes
    let text = format!("scene{} | exist", " | unique | relate[left]".repeat(30_000));
    let p: Program = text.parse().expect("a long pipeline parses");
    assert_eq!(p.depth(), 60_002);
    assert_eq!(p.to_string(), text);
    let g = graph();
    assert!(p.eval(&g).is_err(), "`unique` of the whole two-object scene has no answer");
    assert_eq!(p.eval_compiled(&g), None);
    let mut set = CompiledSet::new();
    set.add(&p);
    assert!(p.subprogram(p.nodes().len() - 2).depth() == 60_001);
    let r = lang::render(&p).expect_err("not a sentence");
    assert!(r.to_string().contains("nesting deeper than"), "{r}");
    // the JSON form round-trips
    let back = Program::from_clevr_json(&p.to_clevr_json().to_string()).unwrap();
    assert_eq!(back, p);
    // a long conjunction renders (in a loop) and parses back
    let goal = "push the red ball left of the blue ball";
    let conj = lang::parse(&vec![goal; 200].join(", and ")).unwrap();
    let said = lang::render(&conj).unwrap();
    assert_eq!(lang::parse(&said).unwrap(), conj);
}

#[test]
fn program_texts_past_the_limits_are_located_errors() {
    let deep = format!("{}scene{}", "union(scene, ".repeat(100_000), ")".repeat(100_000));
    let e = deep.parse::<Program>().expect_err("too deep");
    assert!(e.message.starts_with(&format!("nesting deeper than {MAX_NESTING}")), "{}", e.message);
    assert_eq!(e.span().0, "union(scene, ".len() * MAX_NESTING + "union".len(), "the first `(` past the limit");
    let ok = format!("{}scene{} | count", "union(scene, ".repeat(MAX_NESTING), ")".repeat(MAX_NESTING));
    ok.parse::<Program>().expect("nesting at the limit parses");
    let long = format!("scene{}", " | filter_color[red]".repeat(70_000));
    let e = long.parse::<Program>().expect_err("too many nodes");
    assert!(e.message.contains("at most 65535 nodes"), "{}", e.message);
}

#[test]
fn shared_inputs_are_counted_before_the_tree_is_written_out() {
    // node k is union(k-1, k-1): a DAG of 61 nodes whose tree has 2^61 - 1
    let mut nodes = vec![r#"{"function":"scene","inputs":[],"value_inputs":[]}"#.to_string()];
    for k in 1..61 {
        nodes.push(format!(r#"{{"function":"union","inputs":[{},{}],"value_inputs":[]}}"#, k - 1, k - 1));
    }
    let json = format!("[{}]", nodes.join(","));
    let t = std::time::Instant::now();
    let e = Program::from_clevr_json(&json).expect_err("exponential");
    assert!(t.elapsed().as_secs_f64() < 1.0, "refused before expanding");
    assert!(e.to_string().contains("shares sub-programs") && e.to_string().contains("2305843009213693951"), "{e}");
    // a small DAG still expands into its tree
    let small = format!("[{}]", nodes[..4].join(","));
    let p = Program::from_clevr_json(&small).unwrap();
    assert_eq!(p.nodes().len(), 15);
    let p2 = Program::from_nodes(p.nodes().to_vec()).unwrap();
    assert_eq!(p, p2);
    // counting saturates instead of overflowing
    let mut many = nodes.clone();
    for k in 61..200 {
        many.push(format!(r#"{{"function":"intersect","inputs":[{},{}],"value_inputs":[]}}"#, k - 1, k - 1));
    }
    let e = Program::from_clevr_json(&format!("[{}]", many.join(","))).unwrap_err();
    assert!(e.to_string().contains(&u64::MAX.to_string()), "{e}");
    assert!(matches!(
        Program::from_nodes(vec![hal::program::Node { op: hal::program::Op::Scene, inputs: [0, 0] }; 70_000]),
        Err(ProgramError::TooLarge)
    ));
}

#[test]
fn deep_json_and_family_files_are_located_errors() {
    let deep_json = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    assert!(Program::from_clevr_json(&deep_json).is_err());
    assert!(Scene::from_json(&deep_json).is_err());
    let deep = format!(
        "family deep\nuse clevr\ntemplate t {{\n  text \"Are there any balls?\"\n  program {}scene{} | exist\n}}\n",
        "union(scene, ".repeat(50_000),
        ")".repeat(50_000)
    );
    let e = Family::parse("deep.family", &deep).expect_err("too deep");
    assert!(e.message.starts_with("nesting deeper than"), "{}", e.message);
    assert_eq!((e.line, e.column), (5, 11 + "union(scene, ".len() * MAX_NESTING + "union".len()));
}
