use super::*;
use crate::scene::{Color, Object, Shape};
use nalgebra::Point3;

fn ball(c: Color, x: f64, y: f64) -> Object {
    Object::large_rubber(c, Shape::Sphere, Point3::new(x, y, 0.13))
}

fn obj(c: Color, s: Shape, x: f64, y: f64) -> Object {
    Object::large_rubber(c, s, Point3::new(x, y, 0.13))
}

/// Standard balls at (x, y) in the order red, blue, green, purple, cyan.
fn standard(xy: [(f64, f64); 5]) -> Scene {
    let c = [Color::Red, Color::Blue, Color::Green, Color::Purple, Color::Cyan];
    Scene::new(c.iter().zip(xy).map(|(&c, (x, y))| ball(c, x, y)).collect()).unwrap()
}

#[test]
fn every_shipped_task_parses() {
    let names: Vec<&str> = shipped_names().collect();
    assert_eq!(
        names,
        [
            "object_arrangement",
            "object_ordering",
            "object_sorting",
            "color_ordering",
            "shape_ordering",
            "color_shape_ordering"
        ]
    );
    for n in names {
        let t = Task::shipped(n).unwrap();
        assert_eq!(t.name, n);
        assert_eq!((t.reward_success, t.reward_otherwise), (0.0, -10.0));
        assert!(t.end_on_success);
    }
    let t = Task::shipped("object_ordering").unwrap();
    assert_eq!(t.reset, ResetRule { at_most: 1, tries: 50 });
    assert_eq!(Task::shipped("object_arrangement").unwrap().reset.at_most, 0);
    assert_eq!(Task::shipped("color_ordering").unwrap().setting, Setting::Diverse);
}

#[test]
fn arrangement_has_ten_statements_and_six_distinct_constraints() {
    let t = Task::shipped("object_arrangement").unwrap();
    assert_eq!(t.constraints.len(), 10);
    let classes = t.equivalence_classes(2000, 0);
    // (4) = (9) = converse of (5); (7) = converse of (2); (10) = converse of (6)
    assert_eq!(classes, [0, 1, 2, 3, 3, 4, 1, 5, 3, 4]);
}

#[test]
fn arrangement_goal_scene_satisfies_every_statement() {
    let t = Task::shipped("object_arrangement").unwrap();
    // purple left, cyan to its right, red right of purple and in front of blue, green right of red
    let goal = standard([(0.0, 0.3), (0.0, -0.05), (0.3, 0.3), (-0.3, 0.3), (0.05, 0.45)]);
    let c = t.check(&goal);
    assert!(c.all(), "{:?}", c.constraints());
    assert_eq!(t.reward(&c), 0.0);
    // mirrored in x: the left/right statements all fail, the front/behind ones hold
    let mirrored = standard([(0.0, 0.3), (0.0, -0.05), (-0.3, 0.3), (0.3, 0.3), (-0.05, 0.45)]);
    let c = t.check(&mirrored);
    assert_eq!(
        c.constraints(),
        [false, false, false, false, false, true, false, true, false, true],
        "only the front/behind statements (6), (8) and (10) hold"
    );
    assert_eq!(t.reward(&c), -10.0);
    assert!(!t.accepts_initial(&c));
}

#[test]
fn ordering_is_the_reference_predicate() {
    let t = Task::shipped("object_ordering").unwrap();
    // cyan, purple, green, blue, red from left to right, all at y = 0.1
    let line = standard([(0.4, 0.1), (0.2, 0.1), (0.0, 0.1), (-0.2, 0.1), (-0.4, 0.1)]);
    assert!(t.check(&line).all());
    // blue only 0.005 left of red: pair (red, blue) fails the margin, the others hold
    let close = standard([(0.4, 0.1), (0.395, 0.1), (0.0, 0.1), (-0.2, 0.1), (-0.4, 0.1)]);
    assert_eq!(t.check(&close).parts, [[false], [true], [true], [true]]);
    // green 0.45 away in y: pairs (blue, green) and (green, purple) fail
    let far = standard([(0.4, 0.1), (0.2, 0.1), (0.0, 0.55), (-0.2, 0.1), (-0.4, 0.1)]);
    assert_eq!(t.check(&far).parts, [[true], [false], [false], [true]]);
    // reversed order: nothing holds, an acceptable initial scene
    let rev = standard([(-0.4, 0.1), (-0.2, 0.1), (0.0, 0.1), (0.2, 0.1), (0.4, 0.1)]);
    let c = t.check(&rev);
    assert_eq!(c.holding(), 0);
    assert!(t.accepts_initial(&c));
    // two pairs hold: more than the reset rule's one
    let two = standard([(0.4, 0.1), (0.2, 0.1), (0.3, 0.1), (-0.2, 0.1), (0.0, 0.1)]);
    assert_eq!(t.check(&two).holding(), 2);
    assert!(!t.accepts_initial(&t.check(&two)));
}

#[test]
fn sorting_puts_four_balls_around_red() {
    let t = Task::shipped("object_sorting").unwrap();
    // red at the centre; blue left, green right, purple behind (−y), cyan in front (+y)
    let goal = standard([(0.0, 0.2), (-0.3, 0.2), (0.3, 0.2), (0.0, -0.1), (0.0, 0.5)]);
    assert!(t.check(&goal).all());
    // blue too far left (0.75 > 0.7): that constraint fails
    let far = standard([(0.0, 0.2), (-0.75, 0.2), (0.3, 0.2), (0.0, -0.1), (0.0, 0.5)]);
    assert_eq!(t.check(&far).constraints(), [false, true, true, true]);
}

#[test]
fn color_ordering_allows_equal_colours_in_either_order() {
    let t = Task::shipped("color_ordering").unwrap();
    assert_eq!(t.parts(5), 4);
    let s = |a: f64, b: f64| {
        Scene::new(vec![
            obj(Color::Red, Shape::Cube, a, 0.1),
            obj(Color::Red, Shape::Sphere, b, 0.1),
            obj(Color::Green, Shape::Cylinder, 0.0, 0.1),
            obj(Color::Cyan, Shape::Sphere, 0.2, 0.1),
            obj(Color::Purple, Shape::Cube, 0.4, 0.1),
        ])
        .unwrap()
    };
    assert!(t.check(&s(-0.4, -0.2)).all());
    assert!(t.check(&s(-0.2, -0.4)).all(), "two reds may swap");
    // the shape order within colours is a different task: the swapped reds break it
    let cs = Task::shipped("color_shape_ordering").unwrap();
    assert!(!cs.check(&s(-0.4, -0.2)).all(), "red cube before red sphere");
    assert!(cs.check(&s(-0.2, -0.4)).all());
    // green moved to the far right: the pairs around it break
    let mut bad = s(-0.4, -0.2);
    bad.objects[2].position.x = 0.6;
    let c = t.check(&bad);
    assert_eq!(c.parts, [vec![true, true, true, false]]);
}

#[test]
fn shape_ordering_reads_shapes() {
    let t = Task::shipped("shape_ordering").unwrap();
    let scene = Scene::new(vec![
        obj(Color::Blue, Shape::Sphere, -0.4, 0.1),
        obj(Color::Red, Shape::Sphere, -0.2, 0.2),
        obj(Color::Green, Shape::Cube, 0.0, 0.1),
        obj(Color::Cyan, Shape::Cylinder, 0.2, 0.1),
        obj(Color::Purple, Shape::Cylinder, 0.4, 0.3),
    ])
    .unwrap();
    assert!(t.check(&scene).all());
    let mut swapped = scene.clone();
    swapped.objects[0].position.x = 0.1; // a sphere between the cube and a cylinder
    assert!(!t.check(&swapped).all());
}

#[test]
fn a_description_must_match_one_object() {
    let t = Task::parse("t.task", "task t\nconstraint left_of(ball, red ball)\n").unwrap();
    let line = standard([(0.4, 0.1), (0.2, 0.1), (0.0, 0.1), (-0.2, 0.1), (-0.4, 0.1)]);
    // "ball" matches five objects: the constraint does not hold
    assert_eq!(t.check(&line).parts, [[false]]);
}

#[test]
fn errors_are_located_and_collected() {
    let text =
        "task bad\nsetting standard\nconstraint \"There is a crimsn ball; are there any blue balls left of it?\"\n\
                constraint near(red ball, blue ball)\nconstraint left_of(red ball)\nsetting diverse\n";
    let e = Task::parse("bad.task", text).unwrap_err();
    let lines: Vec<(usize, usize)> = e.problems.iter().map(|p| (p.line, p.column)).collect();
    assert_eq!(lines, [(3, 24), (4, 12), (5, 12), (6, 1)], "{e:?}");
    assert!(e.problems[0].message.contains("crimsn"), "{}", e.problems[0].message);
    assert!(e.problems[1].message.contains("unknown predicate `near`"));
    assert!(e.problems[2].message.contains("two object descriptions"));
    assert!(e.problems[3].message.contains("second `setting`"));
    assert!(e.to_string().starts_with("bad.task:3:24:"), "{e}");
    assert!(e.to_string().contains("and 3 more problems"), "{e}");

    let e = Task::parse("s.task", "task s\nconstraint sorted(colour red < green)\n").unwrap_err();
    assert_eq!((e.problems[0].line, e.problems[0].column), (2, 19));
    assert!(e.problems[0].message.contains("not an attribute"));
    let e = Task::parse("s.task", "task s\nconstraint sorted(color red < gren, margin 1)\n").unwrap_err();
    assert!(e.problems[0].message.contains("gren"), "{e}");
    let e = Task::parse("s.task", "task s\nconstraint \"How many balls are there?\"\n").unwrap_err();
    assert!(e.problems[0].message.contains("not a yes/no statement"), "{e}");
    let e = Task::parse("s.task", "task s\nreward zero when all hold, -10 otherwise\n").unwrap_err();
    assert_eq!((e.problems[0].line, e.problems[0].column), (2, 8));
    assert!(e.problems[0].message.contains("a number"), "{e}");
    let e = Task::parse("s.task", "task s\n").unwrap_err();
    assert!(e.problems[0].message.contains("at least one `constraint`"));
    let e = Task::parse("s.task", "").unwrap_err();
    assert!(e.problems[0].message.contains("`task <name>`"), "{e}");
    let e = Task::parse("s.task", "task s\nfamily nowhere\nconstraint left_of(red ball, blue ball)\n").unwrap_err();
    assert!(e.problems[0].message.contains("family `nowhere`"), "{e}");
    let e = Task::resolve("no_such_task").unwrap_err();
    assert!(e.to_string().contains("neither a shipped task"), "{e}");
    let e = Task::resolve("/nonexistent/x.task").unwrap_err();
    assert!(e.to_string().starts_with("/nonexistent/x.task: ") && e.to_string().contains("No such file"), "{e}");
    let e = Task::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap_err();
    assert!(e.to_string().contains("a directory"), "{e}");
}

#[test]
fn a_user_task_reads_without_recompiling() {
    let text = "# a task of one's own\ntask pair \"red left of blue\"\nsetting standard\n\
                reward 1 when all hold, 0 otherwise\nreset until at most 0 hold, at most 5 tries\nend never\n\n\
                constraint \"The red ball is left of the blue ball\"\n";
    let t = Task::parse("pair.task", text).unwrap();
    assert_eq!((t.reward_success, t.reward_otherwise, t.end_on_success), (1.0, 0.0, false));
    assert_eq!(t.reset, ResetRule { at_most: 0, tries: 5 });
    assert_eq!(t.constraints[0].line, 8);
    let yes = standard([(-0.2, 0.1), (0.1, 0.1), (0.5, 0.4), (0.5, -0.1), (-0.5, 0.5)]);
    assert!(t.check(&yes).all());
}
