//! A table of hand-written sentences covering every form that
//! `grammar/instruction.pest` claims (CLEVR's phrasings from
//! docs/clevr_templates.md, and the robot goal forms), each with its expected
//! program (pipeline text) and its answer on a small hand-checked scene.

use hal::lang;
use hal::program::Program;
use hal::scene::{Color, Material, Object, RelationGraph, RelationRule, Scene, Shape, Size};
use nalgebra::Point3;

/// The scene, in the table frame (left −x, behind −y):
///
/// ```text
///            y = −0.25   4 large cyan rubber sphere
///   2 ─────────── 0 ─────────── 1      y = 0
///  large green   large red     small blue
///  rubber cyl.   rubber sphere metal cube
///            y = +0.3    3 small red metal cube
/// ```
/// x: 2 at −0.3, 0/3/4 at 0, 1 at +0.3. Under the reference cone rule
/// (cos > 0.6, distance < 0.7) the relations are:
///
/// | R | of 0 | of 1 | of 2 | of 3 | of 4 |
/// |---|---|---|---|---|---|
/// | left   | {2} | {0,2,3,4} | {} | {2} | {2} |
/// | right  | {1} | {} | {0,1,3,4} | {1} | {1} |
/// | behind | {4} | {4} | {4} | {0,1,2,4} | {} |
/// | front  | {3} | {3} | {3} | {} | {0,1,2,3} |
fn scene() -> Scene {
    let o =
        |color, shape, size, material, x, y| Object { color, shape, size, material, position: Point3::new(x, y, 0.13) };
    use Color::*;
    use Material::*;
    use Shape::*;
    use Size::*;
    Scene::new(vec![
        o(Red, Sphere, Large, Rubber, 0.0, 0.0),
        o(Blue, Cube, Small, Metal, 0.3, 0.0),
        o(Green, Cylinder, Large, Rubber, -0.3, 0.0),
        o(Red, Cube, Small, Metal, 0.0, 0.3),
        o(Cyan, Sphere, Large, Rubber, 0.0, -0.25),
    ])
    .unwrap()
}

/// (sentence, program, answer; `None`: no answer)
const TABLE: &[(&str, &str, Option<&str>)] = &[
    // ── zero hop: count, exist, query in their phrasings ──
    (
        "How many cubes are there?",
        "scene | filter_shape[cube] | count",
        Some("2"),
    ),
    (
        "What number of red things are there?",
        "scene | filter_color[red] | count",
        Some("2"),
    ),
    (
        "Are there any metal cylinders?",
        "scene | filter_material[metal] | filter_shape[cylinder] | exist",
        Some("no"),
    ),
    (
        "Is there a big cyan ball?",
        "scene | filter_size[large] | filter_color[cyan] | filter_shape[sphere] | exist",
        Some("yes"),
    ),
    (
        "What shape is the green object?",
        "scene | filter_color[green] | unique | query_shape",
        Some("cylinder"),
    ),
    (
        "What is the material of the blue cube?",
        "scene | filter_color[blue] | filter_shape[cube] | unique | query_material",
        Some("metal"),
    ),
    (
        "How big is the green cylinder?",
        "scene | filter_color[green] | filter_shape[cylinder] | unique | query_size",
        Some("large"),
    ),
    (
        "What is the cyan ball made of?",
        "scene | filter_color[cyan] | filter_shape[sphere] | unique | query_material",
        Some("rubber"),
    ),
    (
        "There is a tiny blue block; what is its size?",
        "scene | filter_size[small] | filter_color[blue] | filter_shape[cube] | unique | query_size",
        Some("small"),
    ),
    (
        "The green cylinder is what color?",
        "scene | filter_color[green] | filter_shape[cylinder] | unique | query_color",
        Some("green"),
    ),
    (
        "The blue cube has what shape?",
        "scene | filter_color[blue] | filter_shape[cube] | unique | query_shape",
        Some("cube"),
    ),
    (
        "There is a cyan thing; what size is it?",
        "scene | filter_color[cyan] | unique | query_size",
        Some("large"),
    ),
    (
        "What color is the small cube?",
        "scene | filter_size[small] | filter_shape[cube] | unique | query_color",
        None, // two small cubes
    ),
    // ── one hop ──
    (
        "How many things are left of the blue cube?",
        "scene | filter_color[blue] | filter_shape[cube] | unique | relate[left] | count",
        Some("4"),
    ),
    (
        "There is a red sphere; how many cubes are right of it?",
        "scene | filter_color[red] | filter_shape[sphere] | unique | relate[right] | filter_shape[cube] | count",
        Some("1"),
    ),
    (
        "Are there any spheres in front of the cyan ball?",
        "scene | filter_color[cyan] | filter_shape[sphere] | unique | relate[front] | filter_shape[sphere] | exist",
        Some("yes"),
    ),
    (
        "What color is the cylinder that is on the left side of the red sphere?",
        "scene | filter_color[red] | filter_shape[sphere] | unique | relate[left] | filter_shape[cylinder] | unique | query_color",
        Some("green"),
    ),
    (
        "The cube that is in front of the red sphere is what color?",
        "scene | filter_color[red] | filter_shape[sphere] | unique | relate[front] | filter_shape[cube] | unique | query_color",
        Some("red"),
    ),
    (
        "What material is the thing behind the red ball?",
        "scene | filter_color[red] | filter_shape[sphere] | unique | relate[behind] | unique | query_material",
        Some("rubber"),
    ),
    (
        "Is there a cube to the right of the green cylinder?",
        "scene | filter_color[green] | filter_shape[cylinder] | unique | relate[right] | filter_shape[cube] | exist",
        Some("yes"),
    ),
    // ── two and three hops, with and without "that is" ──
    (
        "How many things are behind the red cube left of the blue cube?",
        "scene | filter_color[blue] | filter_shape[cube] | unique | relate[left] | filter_color[red] | filter_shape[cube] | unique | relate[behind] | count",
        Some("4"),
    ),
    (
        "Are there any cylinders that are left of the large sphere that is in front of the cyan sphere?",
        "scene | filter_color[cyan] | filter_shape[sphere] | unique | relate[front] | filter_size[large] | filter_shape[sphere] | unique | relate[left] | filter_shape[cylinder] | exist",
        Some("yes"),
    ),
    (
        "How many things are right of the cylinder left of the red sphere behind the small red cube?",
        "scene | filter_size[small] | filter_color[red] | filter_shape[cube] | unique | relate[behind] | filter_color[red] | filter_shape[sphere] | unique | relate[left] | filter_shape[cylinder] | unique | relate[right] | count",
        Some("4"),
    ),
    // ── single_and ──
    (
        "How many things are both left of the blue cube and right of the green cylinder?",
        "intersect(scene | filter_color[blue] | filter_shape[cube] | unique | relate[left], scene | filter_color[green] | filter_shape[cylinder] | unique | relate[right]) | count",
        Some("3"),
    ),
    (
        "What color is the sphere that is behind the small red cube and in front of the cyan ball?",
        "intersect(scene | filter_size[small] | filter_color[red] | filter_shape[cube] | unique | relate[behind], scene | filter_color[cyan] | filter_shape[sphere] | unique | relate[front]) | filter_shape[sphere] | unique | query_color",
        Some("red"),
    ),
    // ── single_or ──
    (
        "How many things are either cubes or cylinders?",
        "union(scene | filter_shape[cube], scene | filter_shape[cylinder]) | count",
        Some("3"),
    ),
    (
        "How many rubber things are red spheres or green cylinders?",
        "union(scene | filter_color[red] | filter_shape[sphere], scene | filter_color[green] | filter_shape[cylinder]) | filter_material[rubber] | count",
        Some("2"),
    ),
    (
        "What number of objects are either small cubes or spheres that are left of the blue cube?",
        "union(scene | filter_size[small] | filter_shape[cube], scene | filter_color[blue] | filter_shape[cube] | unique | relate[left] | filter_shape[sphere]) | count",
        Some("4"),
    ),
    // ── same_relate ──
    (
        "Is there anything else that is the same size as the cyan sphere?",
        "scene | filter_color[cyan] | filter_shape[sphere] | unique | same_size | exist",
        Some("yes"),
    ),
    (
        "Are there any other things that have the same color as the blue cube?",
        "scene | filter_color[blue] | filter_shape[cube] | unique | same_color | exist",
        Some("no"),
    ),
    (
        "Is there any other thing of the same material as the green cylinder?",
        "scene | filter_color[green] | filter_shape[cylinder] | unique | same_material | exist",
        Some("yes"),
    ),
    (
        "Is there another cube that has the same shape as the blue cube?",
        "scene | filter_color[blue] | filter_shape[cube] | unique | same_shape | filter_shape[cube] | exist",
        Some("yes"),
    ),
    (
        "Are there any other things that are made of the same material as the blue cube?",
        "scene | filter_color[blue] | filter_shape[cube] | unique | same_material | exist",
        Some("yes"),
    ),
    (
        "How many cylinders have the same shape as the green cylinder?",
        "scene | filter_color[green] | filter_shape[cylinder] | unique | same_shape | filter_shape[cylinder] | count",
        Some("0"),
    ),
    (
        "How many other things are made of the same material as the red cube?",
        "scene | filter_color[red] | filter_shape[cube] | unique | same_material | count",
        Some("1"),
    ),
    (
        "What number of other objects are there of the same size as the blue cube?",
        "scene | filter_color[blue] | filter_shape[cube] | unique | same_size | count",
        Some("1"),
    ),
    (
        "How many cubes are there of the same size as the cyan sphere?",
        "scene | filter_color[cyan] | filter_shape[sphere] | unique | same_size | filter_shape[cube] | count",
        Some("0"),
    ),
    (
        "What color is the other cube that is the same size as the blue cube?",
        "scene | filter_color[blue] | filter_shape[cube] | unique | same_size | filter_shape[cube] | unique | query_color",
        Some("red"),
    ),
    // ── attribute comparisons ──
    (
        "Do the red sphere and the cyan sphere have the same shape?",
        "equal_shape(scene | filter_color[red] | filter_shape[sphere] | unique | query_shape, scene | filter_color[cyan] | filter_shape[sphere] | unique | query_shape)",
        Some("yes"),
    ),
    (
        "Is the material of the blue cube the same as the green cylinder?",
        "equal_material(scene | filter_color[blue] | filter_shape[cube] | unique | query_material, scene | filter_color[green] | filter_shape[cylinder] | unique | query_material)",
        Some("no"),
    ),
    (
        "Are the red cube and the blue cube made of the same material?",
        "equal_material(scene | filter_color[red] | filter_shape[cube] | unique | query_material, scene | filter_color[blue] | filter_shape[cube] | unique | query_material)",
        Some("yes"),
    ),
    // reported by the CLEVR generator (briefs/clevr_failures.txt): zero_hop #1,
    // comparison #10 (with and without "that is") and #12
    (
        "Are any red metal cubes visible?",
        "scene | filter_color[red] | filter_material[metal] | filter_shape[cube] | exist",
        Some("yes"),
    ),
    (
        "Are any cyan cylinders visible?",
        "scene | filter_color[cyan] | filter_shape[cylinder] | exist",
        Some("no"),
    ),
    (
        "Is the cylinder that is to the left of the red sphere made of the same material as the cyan sphere?",
        "equal_material(scene | filter_color[red] | filter_shape[sphere] | unique | relate[left] | filter_shape[cylinder] | unique | query_material, scene | filter_color[cyan] | filter_shape[sphere] | unique | query_material)",
        Some("yes"),
    ),
    (
        "Is the cube to the right of the red sphere made of the same material as the small red thing?",
        "equal_material(scene | filter_color[red] | filter_shape[sphere] | unique | relate[right] | filter_shape[cube] | unique | query_material, scene | filter_size[small] | filter_color[red] | unique | query_material)",
        Some("yes"),
    ),
    (
        "Is the cube right of the red sphere made of the same material as the sphere in front of the cyan sphere?",
        "equal_material(scene | filter_color[red] | filter_shape[sphere] | unique | relate[right] | filter_shape[cube] | unique | query_material, scene | filter_color[cyan] | filter_shape[sphere] | unique | relate[front] | filter_shape[sphere] | unique | query_material)",
        Some("no"),
    ),
    (
        "There is a green cylinder; is its size the same as the red sphere?",
        "equal_size(scene | filter_color[green] | filter_shape[cylinder] | unique | query_size, scene | filter_color[red] | filter_shape[sphere] | unique | query_size)",
        Some("yes"),
    ),
    (
        "Does the blue cube have the same color as the small red cube?",
        "equal_color(scene | filter_color[blue] | filter_shape[cube] | unique | query_color, scene | filter_size[small] | filter_color[red] | filter_shape[cube] | unique | query_color)",
        Some("no"),
    ),
    (
        "Is the cyan ball the same size as the small cube?",
        "equal_size(scene | filter_color[cyan] | filter_shape[sphere] | unique | query_size, scene | filter_size[small] | filter_shape[cube] | unique | query_size)",
        None, // two small cubes
    ),
    (
        "There is a small blue cube; does it have the same size as the red cube?",
        "equal_size(scene | filter_size[small] | filter_color[blue] | filter_shape[cube] | unique | query_size, scene | filter_color[red] | filter_shape[cube] | unique | query_size)",
        Some("yes"),
    ),
    (
        "There is a cyan sphere; is it the same color as the red sphere?",
        "equal_color(scene | filter_color[cyan] | filter_shape[sphere] | unique | query_color, scene | filter_color[red] | filter_shape[sphere] | unique | query_color)",
        Some("no"),
    ),
    (
        "Is the size of the green cylinder the same as the red ball?",
        "equal_size(scene | filter_color[green] | filter_shape[cylinder] | unique | query_size, scene | filter_color[red] | filter_shape[sphere] | unique | query_size)",
        Some("yes"),
    ),
    // ── integer comparisons ──
    (
        "Are there more cubes than cylinders?",
        "greater_than(scene | filter_shape[cube] | count, scene | filter_shape[cylinder] | count)",
        Some("yes"),
    ),
    (
        "Are there fewer spheres than metal things?",
        "less_than(scene | filter_shape[sphere] | count, scene | filter_material[metal] | count)",
        Some("no"),
    ),
    (
        "Are there an equal number of large things and small things?",
        "equal_integer(scene | filter_size[large] | count, scene | filter_size[small] | count)",
        Some("no"),
    ),
    (
        "Are there the same number of rubber spheres and metal cubes?",
        "equal_integer(scene | filter_material[rubber] | filter_shape[sphere] | count, scene | filter_material[metal] | filter_shape[cube] | count)",
        Some("yes"),
    ),
    (
        "Is the number of red things greater than the number of cylinders?",
        "greater_than(scene | filter_color[red] | count, scene | filter_shape[cylinder] | count)",
        Some("yes"),
    ),
    (
        "Is the number of cubes left of the red sphere less than the number of things behind the red cube?",
        "less_than(scene | filter_color[red] | filter_shape[sphere] | unique | relate[left] | filter_shape[cube] | count, scene | filter_color[red] | filter_shape[cube] | unique | relate[behind] | count)",
        Some("yes"),
    ),
    // ── CLEVR-Robot forms ──
    (
        "There is a red ball; are there any matte cyan spheres behind it?",
        "scene | filter_color[red] | filter_shape[sphere] | unique | relate[behind] | filter_color[cyan] | filter_material[rubber] | filter_shape[sphere] | exist",
        Some("yes"),
    ),
    (
        "There is a rubber red sphere, are there any cyan balls left it?",
        "scene | filter_color[red] | filter_material[rubber] | filter_shape[sphere] | unique | relate[left] | filter_color[cyan] | filter_shape[sphere] | exist",
        Some("no"),
    ),
    (
        "There is a large green rubber cylinder; are there any large cyan rubber spheres right it?",
        "scene | filter_size[large] | filter_color[green] | filter_material[rubber] | filter_shape[cylinder] | unique | relate[right] | filter_size[large] | filter_color[cyan] | filter_material[rubber] | filter_shape[sphere] | exist",
        Some("yes"),
    ),
    (
        "Is the blue cube on the right side of the red sphere?",
        "scene | filter_color[red] | filter_shape[sphere] | unique | relate[right] | filter_color[blue] | filter_shape[cube] | exist",
        Some("yes"),
    ),
    // ── goals: declarative, imperative, conjoined ──
    (
        "The cyan sphere is behind the red sphere.",
        "scene | filter_color[red] | filter_shape[sphere] | unique | relate[behind] | filter_color[cyan] | filter_shape[sphere] | exist",
        Some("yes"),
    ),
    (
        "The blue cube is left of the red sphere",
        "scene | filter_color[red] | filter_shape[sphere] | unique | relate[left] | filter_color[blue] | filter_shape[cube] | exist",
        Some("no"),
    ),
    (
        "Push the green cylinder to the left of the blue cube",
        "scene | filter_color[blue] | filter_shape[cube] | unique | relate[left] | filter_color[green] | filter_shape[cylinder] | exist",
        Some("yes"),
    ),
    (
        "Place the blue cube right of the red sphere!",
        "scene | filter_color[red] | filter_shape[sphere] | unique | relate[right] | filter_color[blue] | filter_shape[cube] | exist",
        Some("yes"),
    ),
    (
        "Move the red cube in front of the cyan ball and put the cyan ball behind the red sphere",
        "and(scene | filter_color[cyan] | filter_shape[sphere] | unique | relate[front] | filter_color[red] | filter_shape[cube] | exist, scene | filter_color[red] | filter_shape[sphere] | unique | relate[behind] | filter_color[cyan] | filter_shape[sphere] | exist)",
        Some("yes"),
    ),
    (
        "The red sphere is left of the blue cube, the blue cube is right of the green cylinder and the green cylinder is behind the red cube.",
        "and(and(scene | filter_color[blue] | filter_shape[cube] | unique | relate[left] | filter_color[red] | filter_shape[sphere] | exist, scene | filter_color[green] | filter_shape[cylinder] | unique | relate[right] | filter_color[blue] | filter_shape[cube] | exist), scene | filter_color[red] | filter_shape[cube] | unique | relate[behind] | filter_color[green] | filter_shape[cylinder] | exist)",
        Some("yes"),
    ),
    (
        "Get the red cube behind the blue cube; the cyan sphere is in front of the red sphere",
        "and(scene | filter_color[blue] | filter_shape[cube] | unique | relate[behind] | filter_color[red] | filter_shape[cube] | exist, scene | filter_color[red] | filter_shape[sphere] | unique | relate[front] | filter_color[cyan] | filter_shape[sphere] | exist)",
        Some("no"),
    ),
    (
        "The sphere that is behind the red cube is left of the blue cube",
        "intersect(scene | filter_color[red] | filter_shape[cube] | unique | relate[behind], scene | filter_color[blue] | filter_shape[cube] | unique | relate[left]) | filter_shape[sphere] | exist",
        Some("yes"),
    ),
];

#[test]
fn every_sentence_parses_to_its_program_and_answers() {
    let g = RelationGraph::new(&scene(), &RelationRule::default());
    let mut failures = vec![];
    for &(text, want, answer) in TABLE {
        let want: Program = want.parse().unwrap_or_else(|e| panic!("bad expected program for `{text}`: {e}"));
        let got = match lang::parse(text) {
            Ok(p) => p,
            Err(e) => {
                failures.push(format!("`{text}` does not parse: {e}"));
                continue;
            }
        };
        if got != want {
            failures.push(format!("`{text}`\n   parses to {got}\n   expected  {want}"));
            continue;
        }
        let value = got.eval(&g).ok().map(|v| v.to_string());
        if value.as_deref() != answer {
            failures.push(format!("`{text}` answers {value:?}, expected {answer:?}"));
        }
        // the compiled path agrees, and Ψ is "the answer is yes"
        assert_eq!(got.eval_compiled(&g), got.eval(&g).ok(), "{text}");
        assert_eq!(got.holds(&g), answer == Some("yes"), "{text}");
    }
    assert!(failures.is_empty(), "{} of {} sentences fail:\n{}", failures.len(), TABLE.len(), failures.join("\n"));
}

/// Goals and their question forms are one meaning (lang module docs).
#[test]
fn goal_and_question_forms_agree() {
    let forms = [
        "There is a red sphere; are there any blue cubes right of it?",
        "Are there any blue cubes right of the red sphere?",
        "Is there a blue cube right of the red sphere?",
        "Is the blue cube right of the red sphere?",
        "The blue cube is right of the red sphere",
        "Push the blue cube to the right of the red sphere",
        "move the blue cube on the right side of the red sphere.",
    ];
    let p0 = lang::parse(forms[0]).unwrap();
    for f in &forms[1..] {
        assert_eq!(lang::parse(f).unwrap(), p0, "{f}");
    }
}

/// Case does not matter; "colour" is "color".
#[test]
fn case_and_spelling_variants() {
    let a = lang::parse("WHAT COLOUR IS THE BLUE CUBE?").unwrap();
    let b = lang::parse("What color is the blue cube?").unwrap();
    assert_eq!(a, b);
}

/// Regression: CLEVR's comparison template "Is the <X> made of the same
/// material as the <Y>?" (comparison.json #2, #10–#12) once failed to parse:
/// the anchor's noun phrase greedily took "made of the same material as the
/// cylinder" as its own post-modifier. `compare_attr` now reads X as a
/// `relation_anchor`, whose noun phrases take relations only.
#[test]
fn bug_is_x_made_of_the_same_material_as_y() {
    let got = lang::parse("Is the red sphere made of the same material as the cylinder?").unwrap();
    let want: Program = "equal_material(scene | filter_color[red] | filter_shape[sphere] | unique | query_material, \
                         scene | filter_shape[cylinder] | unique | query_material)"
        .parse()
        .unwrap();
    assert_eq!(got, want);
}

/// "other", "another" and "anything else" mean what CLEVR means: not the
/// object compared against, which `relate` and `same_*` already exclude; a
/// noun phrase compared with no object is refused where the word is.
#[test]
fn other_means_not_the_anchor_or_is_refused() {
    let g = RelationGraph::new(&scene(), &RelationRule::clevr());
    for (with, without) in [
        (
            "Are there any other things that have the same color as the blue cube?",
            "Are there any things that have the same color as the blue cube?",
        ),
        ("Is there another cube left of the red sphere?", "Is there a cube left of the red sphere?"),
        ("How many other things are left of the cube?", "How many things are left of the cube?"),
        ("Push the other sphere left of the blue cube", "Push the sphere left of the blue cube"),
    ] {
        let (a, b) = (lang::parse(with).unwrap(), lang::parse(without).unwrap());
        assert_eq!(a, b, "{with}");
    }
    // the anchor itself is never counted: same_* and relate exclude it
    let p = lang::parse("Is there anything else that is the same size as the cyan sphere?").unwrap();
    let anchor = lang::parse("What size is the cyan sphere?").unwrap();
    let size = anchor.eval(&g).unwrap().to_string();
    let others = scene().objects.iter().filter(|o| o.size.name() == size).count() - 1;
    assert_eq!(p.eval(&g).unwrap().to_string(), if others > 0 { "yes" } else { "no" });
    for (text, word) in [
        ("Are there any other cubes?", "other"),
        ("Is there anything else?", "anything else"),
        ("Is there another red sphere?", "another"),
        ("There is another cube; what color is it?", "another"),
        ("How many other things are either cubes or spheres?", "other"),
        ("Is the sphere left of the other cube?", "other"),
    ] {
        let e = lang::parse(text).expect_err(text);
        let [lang::Problem::OtherWithoutAnchor { span }] = e.problems[..] else { panic!("{text}: {:?}", e.problems) };
        assert_eq!(&text[span.0..span.1], word, "{text}");
        assert!(e.to_string().starts_with("other than what?"), "{e}");
    }
}
