//! Motion statements: `moved[R]` over a transition (s, s′), their sentences
//! ("push the red ball left of where it was"), and the shipped motion
//! families that the unary relabels of hindsight relabeling draw from.

use hal::family::Family;
use hal::program::{CompiledSet, EvalError, Program, Value};
use hal::scene::{Relation, RelationGraph, RelationRule, Scene};
use hal::supervisor::Supervisor;

/// Five large rubber spheres of the standard setting at the given x, y.
fn spheres(at: [(f64, f64); 5]) -> Scene {
    let colors = ["red", "blue", "green", "purple", "cyan"];
    let objects: Vec<String> = colors
        .iter()
        .zip(at)
        .map(|(c, (x, y))| {
            format!(
                r#"{{"color":"{c}","shape":"sphere","size":"large","material":"rubber","position":[{x},{y},0.13]}}"#
            )
        })
        .collect();
    Scene::from_json(&format!(r#"{{"objects":[{}]}}"#, objects.join(","))).unwrap()
}

const START: [(f64, f64); 5] = [(0.0, 0.0), (0.5, 0.0), (-0.5, 0.0), (0.0, 0.5), (0.0, -0.5)];

fn step(moves: &[(usize, f64, f64)]) -> RelationGraph {
    let mut after = START;
    for &(i, dx, dy) in moves {
        after[i].0 += dx;
        after[i].1 += dy;
    }
    RelationGraph::transition(&spheres(START), &spheres(after), &RelationRule::default(), 0.05)
}

#[test]
fn a_moved_object_moved_in_the_direction_nearest_its_displacement() {
    // red mostly left (and a little to the front), blue to the front, green too little, purple behind
    let moves = [(0, -0.2, 0.1), (1, 0.0, 0.3), (2, 0.03, 0.0), (3, 0.01, -0.4)];
    let g = step(&moves);
    let moved = |r| g.moved(r).unwrap().iter().collect::<Vec<_>>();
    assert_eq!(moved(Relation::Left), vec![0]);
    assert_eq!(moved(Relation::Right), Vec::<usize>::new());
    assert_eq!(moved(Relation::Front), vec![1]);
    assert_eq!(moved(Relation::Behind), vec![3]);
    // the relations are those of the later scene
    let mut after = START;
    for (i, dx, dy) in moves {
        after[i].0 += dx;
        after[i].1 += dy;
    }
    let later = RelationGraph::new(&spheres(after), &RelationRule::default());
    for r in Relation::ALL {
        for i in 0..5 {
            assert_eq!(g.related(*r, i), later.related(*r, i));
        }
    }
}

#[test]
fn moved_holds_of_a_transition_and_has_no_answer_on_one_scene() {
    let p: Program = "scene | filter_color[red] | filter_shape[sphere] | unique | moved[left]".parse().unwrap();
    assert_eq!(p.to_string(), "scene | filter_color[red] | filter_shape[sphere] | unique | moved[left]");
    assert_eq!(p.output_type(), hal::program::Type::Bool);
    assert_eq!(p.eval(&step(&[(0, -0.2, 0.0)])), Ok(Value::Bool(true)));
    assert_eq!(p.eval(&step(&[(0, 0.2, 0.0)])), Ok(Value::Bool(false)));
    assert_eq!(p.eval(&step(&[])), Ok(Value::Bool(false)));
    let one = RelationGraph::new(&spheres(START), &RelationRule::default());
    assert!(matches!(p.eval(&one), Err(EvalError::NoTransition { node: 4, .. })));
    assert!(!p.holds(&one));
    // try_holds says why, where holds says false; a state statement is Ψ either way
    assert!(matches!(p.try_holds(&one), Err(EvalError::NoTransition { node: 4, .. })));
    assert_eq!(p.try_holds(&step(&[(0, -0.2, 0.0)])), Ok(true));
    let state: Program = "scene | filter_color[blue] | unique | relate[front] | exist".parse().unwrap();
    assert_eq!(state.try_holds(&one), Ok(state.holds(&one)));
    // scenes of different sizes are no transition
    let four = Scene::new(spheres(START).objects[..4].to_vec()).unwrap();
    let e = RelationGraph::try_transition(&spheres(START), &four, &RelationRule::default(), 0.05).unwrap_err();
    assert_eq!((e.before, e.after), (5, 4));
    assert!(e.to_string().contains("holds 5 objects and the scene after 4"), "{e}");
    // the compiled path agrees, on both kinds of graph
    for g in [one, step(&[(0, -0.2, 0.0)]), step(&[(0, 0.0, 0.2)])] {
        assert_eq!(p.eval_compiled(&g), p.eval(&g).ok());
    }
    // a bracketed value is required, and must be a relation
    let e = "scene | unique | moved".parse::<Program>().unwrap_err().to_string();
    assert!(e.contains("`moved` needs a value in brackets"), "{e}");
    let e = "scene | unique | moved[up]".parse::<Program>().unwrap_err().to_string();
    assert!(e.contains("up"), "{e}");
}

#[test]
fn motion_goals_parse_to_moved_and_render_back() {
    let want: Program = "scene | filter_color[red] | filter_shape[sphere] | unique | moved[left]".parse().unwrap();
    for text in [
        "Push the red ball left of where it was",
        "move the red sphere to the left of where it was.",
        "The red ball is on the left side of where it was",
    ] {
        assert_eq!(hal::lang::parse(text).unwrap(), want, "{text}");
    }
    let behind = hal::lang::parse("Push the red ball behind where it was").unwrap();
    assert_eq!(behind.to_string(), "scene | filter_color[red] | filter_shape[sphere] | unique | moved[behind]");
    let front = hal::lang::parse("The blue ball is in front of where it was").unwrap();
    assert_eq!(front.to_string(), "scene | filter_color[blue] | filter_shape[sphere] | unique | moved[front]");
    // rendered and parsed back
    for p in [&want, &behind, &front] {
        let text = hal::lang::render(p).unwrap();
        assert_eq!(&hal::lang::parse(&text).unwrap(), p, "{text}");
    }
    assert_eq!(hal::lang::render(&want).unwrap(), "The red sphere is left of where it was");
    // with a relation goal: both must hold, the motion over the transition
    let both =
        hal::lang::parse("Push the red ball left of where it was and the blue ball is right of the red ball").unwrap();
    assert!(both.holds(&step(&[(0, -0.1, 0.0)])));
    assert!(!both.holds(&step(&[(0, 0.0, 0.2)])));
    // a relation goal anchored on an object still parses as before
    assert_eq!(
        hal::lang::parse("Push the red ball left of the blue ball").unwrap().to_string(),
        "scene | filter_color[blue] | filter_shape[sphere] | unique | relate[left] | filter_color[red] | filter_shape[sphere] | exist"
    );
}

#[test]
fn a_motion_goal_said_of_one_scene_names_its_words() {
    let text = "Push the red ball left of where it was";
    let p = hal::lang::parse(text).unwrap();
    let e = p.eval(&RelationGraph::new(&spheres(START), &RelationRule::default())).unwrap_err();
    assert_eq!(e.span().map(|(a, b)| &text[a..b]), Some("where it was"));
    assert_eq!(
        e.located("instruction", text).to_string(),
        "`where it was` is said of a transition, a scene before and after, but there is one scene"
    );
    // a subject that names no single object fails at the subject, as any goal's anchor does
    let p = hal::lang::parse("Push the ball left of where it was").unwrap();
    let e = p.eval(&step(&[])).unwrap_err();
    assert_eq!(
        e.located("instruction", "Push the ball left of where it was").to_string(),
        "`the ball` must name exactly one object, but 5 match"
    );
    // "where it was" needs its three words
    let e = hal::lang::parse("Push the red ball left of where it").unwrap_err().to_string();
    assert!(e.contains("was") || e.contains("where it was"), "{e}");
}

#[test]
fn the_motion_families_say_which_object_moved_and_where() {
    let f = Family::shipped("clevr_motion").unwrap();
    let set = f.instructions().unwrap();
    assert_eq!(set.meanings().len(), 20);
    assert_eq!(f.verify().unwrap(), set.len());
    let d = Family::shipped("clevr_diverse_motion").unwrap();
    assert_eq!(d.instructions().unwrap().meanings().len(), 60);
    assert_eq!(d.verify().unwrap(), 60);

    // the supervisor over a transition: exactly the statements of the objects that moved
    let mut sup = Supervisor::new(set.clone(), RelationRule::default());
    let holding = |sup: &mut Supervisor, g: &RelationGraph| -> Vec<String> {
        let truth = sup.evaluate(g).clone();
        let mut v: Vec<String> = truth.iter().map(|m| set.meanings()[m].program.to_string()).collect();
        v.sort();
        v
    };
    let got = holding(&mut sup, &step(&[(0, -0.2, 0.0), (4, 0.0, 0.3)]));
    assert_eq!(
        got,
        vec![
            "scene | filter_color[cyan] | filter_shape[sphere] | unique | moved[front]",
            "scene | filter_color[red] | filter_shape[sphere] | unique | moved[left]",
        ]
    );
    // and none on a state
    assert!(holding(&mut sup, &RelationGraph::new(&spheres(START), &RelationRule::default())).is_empty());
    // compiled together, the 20 programs share their subjects
    let mut c = CompiledSet::new();
    for m in set.meanings() {
        c.add(&m.program);
    }
    assert!(c.instructions() < 20 * 5);
}

#[test]
fn hal_check_says_a_motion_goal_over_a_transition_and_asks_for_one() {
    use crate::common::{hal, stdout, tmp};
    let d = tmp("motion", "check");
    let mut after = START;
    after[0].0 -= 0.2;
    let (s0, s1, s2) = (d.join("before.json"), d.join("after.json"), d.join("four.json"));
    std::fs::write(&s0, spheres(START).to_json()).unwrap();
    std::fs::write(&s1, spheres(after).to_json()).unwrap();
    let mut four = spheres(START);
    four.objects.pop();
    std::fs::write(&s2, four.to_json()).unwrap();
    let (b, a) = (s0.to_str().unwrap(), s1.to_str().unwrap());
    let check = |text: &str, before: &str| stdout(&hal(&["check", "--before", before, "--scene", a, text]));
    assert_eq!(check("Push the red ball left of where it was", b), "true\n");
    assert_eq!(check("Push the red ball right of where it was", b), "false\n");
    assert_eq!(check("The blue ball is left of where it was", b), "false\n");
    // state statements read the later scene
    assert_eq!(check("The red ball is left of the green ball", b), "false\n");
    assert_eq!(check("The red ball is right of the green ball", b), "true\n");
    // a larger threshold: the red ball did not move
    let o =
        hal(&["check", "--before", b, "--scene", a, "--threshold", "0.3", "Push the red ball left of where it was"]);
    assert_eq!(stdout(&o), "false\n");
    // over one scene, the error names the words and asks for the scene before
    let o = hal(&["check", "--scene", a, "Push the red ball left of where it was"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--before") && err.contains("`where it was` is said of a transition"), "{err}");
    // a transition keeps its objects
    let o = hal(&["check", "--before", s2.to_str().unwrap(), "--scene", a, "Push the red ball left of where it was"]);
    // (the words of the report, without miette's wrapping)
    let err = String::from_utf8_lossy(&o.stderr).split_whitespace().filter(|w| *w != "│").collect::<Vec<_>>().join(" ");
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("holds 4 objects and the scene after 5: a transition keeps its objects"), "{err}");
    assert!(err.contains("four.json"), "the error names the file: {err}");
}
