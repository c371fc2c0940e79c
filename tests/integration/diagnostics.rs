//! Snapshots of user-facing errors (DESIGN §5.3), rendered by miette's
//! graphical handler without colours. Each must name the problem and point
//! at the offending word.

use crate::common;

use common::render;
use hal::family::{Family, FamilyError};
use hal::lang;
use hal::scene::Scene;

fn instruction(name: &str, text: &str) {
    let e = lang::parse(text).expect_err(text);
    insta::assert_snapshot!(name, render(&e));
}

fn family(name: &str, text: &str) -> FamilyError {
    let e = Family::parse("bad.family", text).expect_err(name);
    insta::assert_snapshot!(name, render(&e));
    e
}

fn scene(name: &str, text: &str) {
    let e = Scene::from_json(text).expect_err(name);
    insta::assert_snapshot!(name, render(&e));
}

// ───────────────────────────── instructions ─────────────────────────────

#[test]
fn missing_noun() {
    instruction("missing_noun", "Is there a red?");
}

#[test]
fn trailing_garbage() {
    instruction("trailing_garbage", "Is there a red ball? Yes, there is.");
}

#[test]
fn not_a_question() {
    // an introduction with nothing after it: neither a question nor a goal
    instruction("not_a_question", "There is a red ball");
}

#[test]
fn empty_instruction() {
    instruction("empty_instruction", "");
}

#[test]
fn unknown_word_with_suggestion() {
    instruction("unknown_word_crimsn", "Is there a crimsn ball?");
    instruction("unknown_word_bals", "Are there any red bals?");
}

#[test]
fn unknown_relation_word() {
    instruction("unknown_relation_lefft", "There is a red ball; are there any cubes lefft of it?");
}

#[test]
fn two_colours_on_one_noun() {
    instruction("two_colours", "Is there a red blue ball?");
}

/// "both" promises an "and …": without it the sentence is an error, pointing
/// where the "and" should be.
#[test]
fn dangling_both() {
    instruction("dangling_both", "How many cubes are both left of the sphere?");
    let e = lang::parse("There is a red ball; are there any cubes both left of it?").unwrap_err();
    assert!(e.to_string().contains("`and`"), "{e}");
}

#[test]
fn dangling_it() {
    instruction("dangling_it", "Are there any cubes left of it?");
}

#[test]
fn several_problems_are_all_reported() {
    let e = lang::parse("Is there a crimsn bal left of it?").unwrap_err();
    assert!(e.problems.len() >= 2, "{:?}", e.problems);
    instruction("several_problems", "Is there a crimsn bal left of it?");
}

// ───────────────────────────── family files ─────────────────────────────

#[test]
fn family_syntax_error() {
    let e = family("family_syntax_error", "family bad\nuse clevr\ntemplate t {\n    text 12\n}\n");
    assert_eq!((e.line, e.column), (4, 10), "{e}");
    assert!(e.message.contains("quoted string"), "{}", e.message);
    assert_eq!(e.file, "bad.family");
}

/// A missing `:` is reported where it was expected (once it pointed at the
/// start of the declaration: pest names only rules in its errors, and `:`
/// was a bare literal; now it is the rule `colon`).
#[test]
fn family_syntax_error_missing_colon() {
    let text = "family bad \"a family\"\nuse clevr\nslot C color in {red, blue}\n";
    let e = Family::parse("bad.family", text).unwrap_err();
    assert_eq!((e.line, e.column), (3, 8), "{e}");
    assert!(e.message.contains("`:`"), "{}", e.message);
    family("family_syntax_error_missing_colon", text);
    let e = Family::parse("bad.family", "family bad\nuse clevr\nphrase left \"left of\"\n").unwrap_err();
    assert_eq!((e.line, e.column), (3, 13), "{e}");
    assert!(e.message.contains("`:`"), "{}", e.message);
}

#[test]
fn family_unknown_slot_in_text() {
    let e = family(
        "family_unknown_slot_in_text",
        "family bad\nuse clevr\nslot C: color\ntemplate t {\n    text \"Is there a <C3> ball?\"\n    program scene | filter_color[C] | exist\n}\n",
    );
    assert_eq!((e.line, e.column), (5, 23), "{e}");
    assert!(e.message.contains("C3"), "{}", e.message);
}

#[test]
fn family_unknown_slot_type() {
    let e = family("family_unknown_slot_type", "family bad\nuse clevr\nslot C: colour\n");
    assert_eq!((e.line, e.column), (3, 9), "{e}");
    assert!(e.message.contains("colour"), "{}", e.message);
}

#[test]
fn family_program_type_error() {
    let e = family(
        "family_program_type_error",
        "family bad\nuse clevr\nslot R: relation\ntemplate t {\n    text \"Is there anything <R> it?\"\n    program scene | relate[R] | exist\n}\n",
    );
    assert_eq!((e.line, e.column), (6, 21), "{e}");
    // names the slot as written, and the value it had
    assert!(e.message.contains("`relate[R]`"), "{}", e.message);
    assert!(e.message.contains("R = left"), "{}", e.message);
}

#[test]
fn family_unknown_base() {
    let e = family("family_unknown_base", "family bad\nuse clever\n");
    assert_eq!((e.line, e.column), (2, 5), "{e}");
    assert!(e.message.contains("clever"), "{}", e.message);
}

// ───────────────────────────── scene files ─────────────────────────────

const OBJ: &str = r#"{"color":"red","shape":"sphere","size":"large","material":"rubber","position":[0,0,0.13]}"#;

#[test]
fn scene_unknown_colour() {
    scene(
        "scene_unknown_colour",
        "{\"objects\":[\n  {\"color\":\"reed\",\"shape\":\"sphere\",\"size\":\"large\",\"material\":\"rubber\",\"position\":[0,0,0.13]}\n]}",
    );
}

#[test]
fn scene_missing_shape() {
    scene(
        "scene_missing_shape",
        "{\"objects\":[\n  {\"color\":\"red\",\"size\":\"large\",\"material\":\"rubber\",\"position\":[0,0,0.13]}\n]}",
    );
}

#[test]
fn scene_nan_coordinate() {
    scene(
        "scene_nan_coordinate",
        "{\"objects\":[\n  {\"color\":\"red\",\"shape\":\"sphere\",\"size\":\"large\",\"material\":\"rubber\",\"position\":[0,NaN,0.13]}\n]}",
    );
}

#[test]
fn scene_huge_coordinate() {
    scene(
        "scene_huge_coordinate",
        "{\"objects\":[\n  {\"color\":\"red\",\"shape\":\"sphere\",\"size\":\"large\",\"material\":\"rubber\",\"position\":[1e999,0,0.13]}\n]}",
    );
}

#[test]
fn scene_too_many_objects() {
    let objs = vec![OBJ; 33].join(",\n");
    scene("scene_too_many_objects", &format!("{{\"objects\":[\n{objs}\n]}}"));
}

// ───────────────────────────── limits and checks ─────────────────────────────

#[test]
fn it_inside_its_introduction() {
    instruction("it_in_intro", "There is a ball left of it; are there any cubes right of it?");
}

#[test]
fn nesting_too_deep() {
    instruction("too_deep", &format!("Are there any cubes {}?", "left of the cube ".repeat(lang::MAX_NESTING)));
}

#[test]
fn other_without_an_anchor() {
    instruction("other_without_anchor", "Are there any other cubes?");
}

#[test]
fn family_problems_are_collected() {
    let e = family(
        "family_collected",
        "family bad\nuse clevr\nlexicon { color red: the }\nslot C: color\ntemplate t {\n    text \"Is there a <C>s ball?\"\n    program scene | exist\n}\ntemplate t {\n    text \"Is there a ball?\"\n    program scene | filter_shape[sphere] | exist\n    program scene | exist\n}\n",
    );
    assert_eq!(e.problems().count(), 4, "{e:?}");
}
