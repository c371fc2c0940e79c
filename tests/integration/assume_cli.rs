//! `assume` through the binary: every command that applies a family to a
//! scene (`hal describe`, `hal check --family`, `hal task check`, `hal
//! rollout --family`) refuses a scene with an object that breaks one of the
//! family's assumptions, names the object and underlines the `assume` in the
//! family file, with exit status 1; a scene that satisfies them still works.

use std::path::Path;
use std::process::{Command, Output};

/// A family of its own `assume` (line 3), over the standard vocabulary.
const RUBBER: &str = "family rubber_balls\nuse clevr\nassume material rubber\n\
    template t {\n    text \"Is there a rubber ball?\"\n    program scene | filter_material[rubber] | filter_shape[sphere] | exist\n}\n";

/// A red rubber sphere and a blue metal one.
const METAL: &str = r#"{"objects": [
  {"color": "red",  "shape": "sphere", "size": "large", "material": "rubber", "position": [-0.2, 0.1, 0.13]},
  {"color": "blue", "shape": "sphere", "size": "large", "material": "metal",  "position": [ 0.2, 0.1, 0.13]}
]}"#;

/// The same scene, both rubber.
const RUBBER_SCENE: &str = r#"{"objects": [
  {"color": "red",  "shape": "sphere", "size": "large", "material": "rubber", "position": [-0.2, 0.1, 0.13]},
  {"color": "blue", "shape": "sphere", "size": "large", "material": "rubber", "position": [ 0.2, 0.1, 0.13]}
]}"#;

/// Runs the binary in `dir` (so that file names in messages stay short).
fn hal(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hal")).args(args).current_dir(dir).env("NO_COLOR", "1").output().unwrap()
}

fn files() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("rubber.family"), RUBBER).unwrap();
    std::fs::write(d.path().join("metal.json"), METAL).unwrap();
    std::fs::write(d.path().join("rubber.json"), RUBBER_SCENE).unwrap();
    d
}

/// stderr of a run that must fail with exit status 1 (and print nothing).
fn refused(o: &Output) -> String {
    assert!(o.stdout.is_empty(), "nothing on stdout: {}", String::from_utf8_lossy(&o.stdout));
    refused_after(o)
}

/// stderr of a run that must fail with exit status 1 (perhaps after some output).
fn refused_after(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "exit status; stderr:\n{err}");
    err
}

/// Whether the diagnostic says `message`, however the terminal width wrapped it.
fn says(err: &str, message: &str) -> bool {
    let squash = |s: &str| s.chars().filter(|c| !c.is_whitespace() && *c != '│').collect::<String>();
    squash(err).contains(&squash(message))
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "failed:\n{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout.clone()).unwrap()
}

/// The lines that show the assumption in the family file, underlined.
fn assert_points_at_the_assumption(err: &str) {
    assert!(err.contains("╭─[rubber.family:3:8]"), "{err}");
    assert!(err.contains(" 3 │ assume material rubber\n"), "{err}");
    assert!(err.contains("   ·        ───────┬───────\n"), "{err}");
    assert!(err.contains("╰── every object is assumed to be rubber"), "{err}");
}

#[test]
fn describe_refuses_a_metal_sphere_under_a_rubber_family() {
    let d = files();
    let err = refused(&hal(d.path(), &["describe", "--scene", "metal.json", "--family", "rubber.family"]));
    assert!(says(&err, "the scene metal.json breaks an assumption of the family"), "{err}");
    assert!(
        says(&err, "object 1 (large blue metal sphere) is metal, but rubber.family:3:8 assumes material rubber of every object"),
        "{err}"
    );
    assert_points_at_the_assumption(&err);
    // the same family on a scene that satisfies it
    let out = ok(&hal(d.path(), &["describe", "--scene", "rubber.json", "--family", "rubber.family"]));
    assert_eq!(out, "true\tIs there a rubber ball?\n");
    // the default family (clevr_standard) assumes rubber too, from its own file
    let err = refused(&hal(d.path(), &["describe", "--scene", "metal.json", "--all-forms"]));
    let text = include_str!("../../grammar/families/clevr_standard.family");
    let line = 1 + text.lines().position(|l| l.starts_with("assume ")).unwrap();
    let at = format!("grammar/families/clevr_standard.family:{line}:20");
    assert!(
        says(
            &err,
            &format!("object 1 (large blue metal sphere) is metal, but {at} assumes material rubber of every object")
        ),
        "{err}"
    );
    assert!(err.contains(&format!("╭─[{at}]")), "{err}");
}

#[test]
fn check_refuses_it_with_the_family_and_takes_it_without() {
    let d = files();
    let q = "Is there a rubber ball?";
    let err = refused(&hal(d.path(), &["check", "--family", "rubber.family", "--scene", "metal.json", q]));
    assert!(says(&err, "object 1 (large blue metal sphere) is metal, but rubber.family:3:8"), "{err}");
    assert_points_at_the_assumption(&err);
    assert_eq!(ok(&hal(d.path(), &["check", "--family", "rubber.family", "--scene", "rubber.json", q])), "true\n");
    // without a family that assumes anything, the CLEVR vocabulary reads any scene
    assert_eq!(ok(&hal(d.path(), &["check", "--scene", "metal.json", "Is there a metal ball?"])), "true\n");
    // batch mode names the line of the scene that breaks it
    std::fs::write(
        d.path().join("scenes.jsonl"),
        format!("{}\n{}\n", RUBBER_SCENE.replace('\n', ""), METAL.replace('\n', "")),
    )
    .unwrap();
    std::fs::write(d.path().join("texts.txt"), format!("{q}\n")).unwrap();
    let o = hal(
        d.path(),
        &["check", "--family", "rubber.family", "--scenes", "scenes.jsonl", "--instructions", "texts.txt"],
    );
    let err = refused_after(&o);
    assert_eq!(String::from_utf8_lossy(&o.stdout), "[true]\n", "the first scene is answered");
    assert!(says(&err, "the scene scenes.jsonl:2 breaks an assumption of the family"), "{err}");
    assert!(says(&err, "object 1 (large blue metal sphere) is metal"), "{err}");
}

#[test]
fn task_check_refuses_a_scene_its_family_does_not_describe() {
    let d = files();
    let five = |material: &str| {
        let o: Vec<String> = ["red", "blue", "green", "purple", "cyan"]
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let m = if i == 2 { material } else { "rubber" };
                format!(
                    r#"{{"color":"{c}","shape":"sphere","size":"large","material":"{m}","position":[{},0.1,0.13]}}"#,
                    -0.4 + 0.2 * i as f64
                )
            })
            .collect();
        format!(r#"{{"objects":[{}]}}"#, o.join(","))
    };
    std::fs::write(d.path().join("five_metal.json"), five("metal")).unwrap();
    std::fs::write(d.path().join("five.json"), five("rubber")).unwrap();
    let err = refused(&hal(d.path(), &["task", "check", "object_ordering", "--scene", "five_metal.json"]));
    assert!(says(&err, "the scene five_metal.json breaks an assumption of the family `clevr_standard`"), "{err}");
    assert!(says(&err, "object 2 (large green metal sphere) is metal"), "{err}");
    let out = ok(&hal(d.path(), &["task", "check", "object_ordering", "--scene", "five.json"]));
    assert!(out.lines().last().unwrap().starts_with("all: "), "{out}");
}

#[test]
fn rollout_refuses_a_family_that_the_worlds_objects_break() {
    let d = files();
    std::fs::write(
        d.path().join("metal.family"),
        "family metal_world\nuse clevr\nassume material metal\n".to_string()
            + "template t {\n    text \"Is there a ball?\"\n    program scene | filter_shape[sphere] | exist\n}\n",
    )
    .unwrap();
    let args = ["rollout", "--backend", "kinematic", "--episodes", "1", "--steps", "2"];
    let err = refused(&hal(d.path(), &[&args[..], &["--family", "metal.family"]].concat()));
    assert!(
        says(
            &err,
            "object 0 (large red rubber sphere) is rubber, but metal.family:3:8 assumes material metal of every object"
        ),
        "{err}"
    );
    assert!(err.contains(" 3 │ assume material metal\n"), "{err}");
    // the standard world is what clevr_standard assumes
    let out = ok(&hal(d.path(), &args));
    assert!(out.contains("episode 0"), "{out}");
}
