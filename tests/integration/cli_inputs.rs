//! Every file-taking command of the `hal` binary, given a missing file, an
//! empty file, a directory, a binary file or a file with a 100 MB line,
//! answers with an error that names the file and exit status 1 (2 for a
//! usage error), in bounded time: never a panic or an abort.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const SCENE: &str = "examples/scene.json";

struct Run {
    code: Option<i32>,
    stderr: String,
    took: Duration,
}

fn hal(args: &[&str]) -> Run {
    let t = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_hal"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("NO_COLOR", "1")
        .output()
        .expect("the binary runs");
    Run { code: out.status.code(), stderr: String::from_utf8_lossy(&out.stderr).into_owned(), took: t.elapsed() }
}

/// The bad inputs, each with the name an error must show.
fn bad_files(dir: &Path) -> Vec<(&'static str, PathBuf)> {
    let p = |name: &str| dir.join(name);
    std::fs::write(p("empty.json"), "").unwrap();
    std::fs::write(p("blank.txt"), "  \n\n").unwrap();
    std::fs::create_dir(p("folder")).unwrap();
    let mut bin = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR".to_vec();
    bin.extend((0..4096u32).map(|i| (i.wrapping_mul(2654435761) >> 24) as u8));
    std::fs::write(p("image.bin"), bin).unwrap();
    // one 100 MB line
    let mut big = vec![b'a'; 100_000_000];
    big.push(b'\n');
    std::fs::write(p("long_line.txt"), big).unwrap();
    vec![
        ("missing", p("no_such_file.json")),
        ("empty", p("empty.json")),
        ("blank", p("blank.txt")),
        ("directory", p("folder")),
        ("binary", p("image.bin")),
        ("100 MB line", p("long_line.txt")),
    ]
}

/// Every command that reads a file, with `{}` where the file goes.
const COMMANDS: &[&[&str]] = &[
    &["check", "--scene", "{}", "Is there a cube?"],
    &["check", "--scenes", "{}", "--instructions", "tests/data/instructions.txt"],
    &["check", "--scenes", "tests/data/scenes.jsonl", "--instructions", "{}"],
    &["check", "--family", "{}", "--scene", SCENE, "Is there a cube?"],
    &["parse", "--family", "{}", "Is there a cube?"],
    &["answer", "--scene", "{}", "What color is the cube?"],
    &["answer", "--scenes", "{}", "--questions", "tests/data/questions.jsonl"],
    &["answer", "--scenes", "tests/data/scenes.jsonl", "--questions", "{}"],
    &["run-program", "--scene", "{}", "tests/data/program.json"],
    &["run-program", "--scene", SCENE, "{}"],
    &["describe", "--scene", "{}"],
    &["describe", "--scene", SCENE, "--family", "{}"],
    &["family", "show", "{}"],
    &["family", "expand", "{}"],
    &["family", "verify", "{}"],
    &["family", "split", "{}"],
    &["render", "--scene", "{}", "--output", "{out}"],
    &["plot", "{}", "--out", "{out}"],
    &["task", "show", "{}"],
    &["task", "check", "{}", "--scene", SCENE],
    &["task", "check", "object_ordering", "--scene", "{}"],
];

#[test]
fn every_file_argument_fails_cleanly_on_every_kind_of_bad_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.png");
    let mut failures = vec![];
    for (kind, file) in bad_files(dir.path()) {
        let shown = file.display().to_string();
        for cmd in COMMANDS {
            let args: Vec<String> = cmd
                .iter()
                .map(|a| match *a {
                    "{}" => shown.clone(),
                    "{out}" => out.display().to_string(),
                    a => a.to_string(),
                })
                .collect();
            let r = hal(&args.iter().map(String::as_str).collect::<Vec<_>>());
            let line = format!("{kind}: hal {}", args.join(" "));
            if r.code != Some(1) {
                failures.push(format!("{line}: exit status {:?}\n{}", r.code, r.stderr));
            } else if r.stderr.contains("panicked") || r.stderr.contains("overflow") {
                failures.push(format!("{line}: {}", r.stderr));
            } else if !r.stderr.contains(&shown) {
                failures.push(format!("{line}: the error does not name the file\n{}", r.stderr));
            } else if r.took > Duration::from_secs(20) {
                failures.push(format!("{line}: took {:?}", r.took));
            }
        }
    }
    assert!(failures.is_empty(), "{} failures:\n{}", failures.len(), failures.join("\n\n"));
}

#[test]
fn the_good_files_of_the_test_work() {
    // the fixtures above are valid, so each failure is the bad file's
    for args in [
        &["check", "--scenes", "tests/data/scenes.jsonl", "--instructions", "tests/data/instructions.txt"][..],
        &["answer", "--scenes", "tests/data/scenes.jsonl", "--questions", "tests/data/questions.jsonl"],
        &["run-program", "--scene", SCENE, "tests/data/program.json"],
    ] {
        let r = hal(args);
        assert_eq!(r.code, Some(0), "hal {}: {}", args.join(" "), r.stderr);
    }
}

#[test]
fn located_errors_inside_files_and_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    let bad_scene = dir.path().join("bad.json");
    std::fs::write(&bad_scene, "{\"objects\": [\n  {\"color\": \"crimson\"}\n]}").unwrap();
    let r = hal(&["describe", "--scene", &bad_scene.display().to_string()]);
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    assert!(r.stderr.contains("bad.json:2:"), "line and column: {}", r.stderr);
    let bad_lines = dir.path().join("instructions.txt");
    std::fs::write(&bad_lines, "Is there a cube?\n\nIs there a crimsn cube?\n").unwrap();
    let r = hal(&["check", "--scenes", "tests/data/scenes.jsonl", "--instructions", &bad_lines.display().to_string()]);
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    assert!(r.stderr.contains("instructions.txt:3"), "the file's own line number: {}", r.stderr);
    // usage errors: exit status 2
    for args in [&["check", "--scenes"][..], &["run-program"], &["family", "show"], &["no-such-command"]] {
        let r = hal(args);
        assert_eq!(r.code, Some(2), "hal {}: {}", args.join(" "), r.stderr);
    }
    // an instruction that used to abort the process
    let r = hal(&["parse", "There is a ball left of it; are there any cubes right of it?"]);
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    assert!(r.stderr.contains("refers to the introduction itself"), "{}", r.stderr);
}
