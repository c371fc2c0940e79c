//! `hal answer` on a question without an answer: the error underlines the
//! noun phrase that had to name exactly one object, as a parse error
//! underlines a word (exit status 1); batch mode names the phrase on the
//! question's line.

use std::process::{Command, Output};

/// Two small cubes and a large red sphere.
const SCENE: &str = r#"{"objects": [
  {"color": "red",  "shape": "cube",   "size": "small", "material": "metal",  "position": [-0.3, 0.0, 0.1]},
  {"color": "blue", "shape": "cube",   "size": "small", "material": "rubber", "position": [ 0.3, 0.0, 0.1]},
  {"color": "red",  "shape": "sphere", "size": "large", "material": "rubber", "position": [ 0.0, 0.3, 0.13]}
]}"#;

fn hal(dir: &std::path::Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hal")).args(args).current_dir(dir).env("NO_COLOR", "1").output().unwrap()
}

fn scene() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("scene.json"), SCENE).unwrap();
    d
}

/// stderr of a run that must fail with status 1.
fn refused(o: &Output) -> String {
    assert_eq!(o.status.code(), Some(1), "stderr:\n{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stderr.clone()).unwrap()
}

#[test]
fn several_objects_for_the_underlines_the_phrase() {
    let d = scene();
    let err = refused(&hal(d.path(), &["answer", "--scene", "scene.json", "What color is the small cube?"]));
    assert_eq!(
        err,
        "Error: hal::no_answer

  × the question has no answer on this scene
  ╰─▶ `the small cube` must name exactly one object, but 2 match
   ╭─[question:1:15]
 1 │ What color is the small cube?
   ·               ───────┬──────
   ·                      ╰── 2 objects match
   ╰────

"
    );
}

#[test]
fn no_object_for_the_introduction_underlines_the_introduction() {
    let d = scene();
    let q = "There is a green sphere; what shape is it?";
    let err = refused(&hal(d.path(), &["answer", "--scene", "scene.json", q]));
    assert!(err.contains("`a green sphere` must name exactly one object, but none matches"), "{err}");
    assert!(err.contains(" 1 │ There is a green sphere; what shape is it?\n   ·          ───────┬──────\n"), "{err}");
    assert!(err.contains("╰── no object matches"), "{err}");
    // a nested phrase: the inner anchor is the one that fails
    let q = "What size is the thing left of the cube?";
    let err = refused(&hal(d.path(), &["answer", "--scene", "scene.json", q]));
    assert!(err.contains("`the cube` must name exactly one object, but 2 match"), "{err}");
    assert!(
        err.contains(" 1 │ What size is the thing left of the cube?\n   ·                                ────┬───\n"),
        "{err}"
    );
    // a question with an answer still gets it
    let o = hal(d.path(), &["answer", "--scene", "scene.json", "What color is the small metal cube?"]);
    assert!(o.status.success());
    assert_eq!(String::from_utf8_lossy(&o.stdout), "red\n");
}

#[test]
fn batch_answers_name_the_phrase_on_the_line() {
    let d = scene();
    std::fs::write(d.path().join("scenes.jsonl"), format!("{}\n", SCENE.replace('\n', ""))).unwrap();
    std::fs::write(
        d.path().join("questions.jsonl"),
        "{\"scene_index\": 0, \"question\": \"What material is the small cube?\"}\n\
         {\"scene_index\": 0, \"question\": \"What material is the sphere?\"}\n",
    )
    .unwrap();
    let o = hal(d.path(), &["answer", "--scenes", "scenes.jsonl", "--questions", "questions.jsonl"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        "error: questions.jsonl:1: no answer: `the small cube` must name exactly one object, but 2 match\nrubber\n"
    );
}
