//! The README's section on writing a family ("Instruction families: the file
//! format"), run as written: its family file (the first `text` block) is
//! saved under the name its commands use, every `$ hal …` line of its
//! `console` blocks is run through the binary in a scratch directory, and
//! what the command prints must be the lines shown under it. The blocks are
//! read from README.md when the test runs, so the test fails when the README
//! and the program drift apart.

use std::path::PathBuf;
use std::process::Command;

const SECTION: &str = "## Instruction families: the file format";

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The README's family section: its fenced blocks, as (info string, body).
fn blocks() -> Vec<(String, String)> {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let start = readme.find(SECTION).unwrap_or_else(|| panic!("README.md has no section `{SECTION}`"));
    let rest = &readme[start + SECTION.len()..];
    let section = &rest[..rest.find("\n## ").unwrap_or(rest.len())];
    let mut out = Vec::new();
    let mut lines = section.lines();
    while let Some(line) = lines.next() {
        if let Some(info) = line.strip_prefix("```") {
            let body: Vec<&str> = lines.by_ref().take_while(|l| !l.starts_with("```")).collect();
            out.push((info.trim().to_string(), body.join("\n") + "\n"));
        }
    }
    out
}

/// One shown command: its arguments (after `hal`) and the lines it prints.
struct Shown {
    line: String,
    args: Vec<String>,
    output: Vec<String>,
}

/// Split a shown command line into words; `"…"` quotes a word with blanks.
fn words(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut chars = line.chars().peekable();
    while let Some(&c) = chars.peek() {
        if c.is_whitespace() {
            chars.next();
        } else if c == '"' {
            chars.next();
            let w: String = chars.by_ref().take_while(|&c| c != '"').collect();
            out.push(w);
        } else {
            let mut w = String::new();
            while let Some(&c) = chars.peek().filter(|c| !c.is_whitespace()) {
                assert!(!"|<>;&$`'\\".contains(c), "`{line}`: the test runs plain commands, not shell (`{c}`)");
                w.push(c);
                chars.next();
            }
            out.push(w);
        }
    }
    out
}

fn commands(console: &str) -> Vec<Shown> {
    let mut out: Vec<Shown> = Vec::new();
    for line in console.lines() {
        match line.strip_prefix("$ ") {
            Some(cmd) => {
                let mut w = words(cmd);
                assert_eq!(w.first().map(String::as_str), Some("hal"), "`{line}`: only `hal` commands are run");
                w.remove(0);
                out.push(Shown { line: line.to_string(), args: w, output: vec![] });
            }
            None => out.last_mut().expect("a console block starts with a `$ ` command").output.push(line.to_string()),
        }
    }
    out
}

/// A line as the comparison sees it: blanks (tabs or spaces) are one space.
fn blanks(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[test]
fn the_readme_family_section_runs_as_shown() {
    let blocks = blocks();
    let family = &blocks.iter().find(|(info, _)| info == "text").expect("the section shows a family file (```text)").1;
    let shown: Vec<Shown> =
        blocks.iter().filter(|(info, _)| info == "console").flat_map(|(_, body)| commands(body)).collect();
    assert!(shown.len() >= 3, "the section shows the family's commands and their output (```console)");

    // The family file: the `.family` argument that is not a file of the repository.
    let mut names: Vec<&str> = shown
        .iter()
        .flat_map(|s| s.args.iter())
        .filter(|a| a.ends_with(".family") && !repo().join(a).is_file())
        .map(String::as_str)
        .collect();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), 1, "the commands name the README's family file once: {names:?}");
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(names[0]), family).unwrap();
    // the library reads it as the binary does
    let f = hal::family::Family::parse(names[0], family).unwrap_or_else(|e| panic!("{:?}", miette::Report::new(e)));
    assert_eq!(format!("{}.family", f.name), names[0], "the file is named after its family");
    // the repository's files the commands read (the example scene), at the same paths
    for a in shown.iter().flat_map(|s| s.args.iter()) {
        let p = repo().join(a);
        if p.is_file() && !a.starts_with('-') {
            let to = dir.path().join(a);
            std::fs::create_dir_all(to.parent().unwrap()).unwrap();
            std::fs::copy(&p, &to).unwrap();
        }
    }

    for s in &shown {
        let o = Command::new(env!("CARGO_BIN_EXE_hal")).args(&s.args).current_dir(dir.path()).output().unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "`{}` failed:\n{}", s.line, String::from_utf8_lossy(&o.stderr));
        let got: Vec<String> = stdout.lines().map(blanks).collect();
        let want: Vec<String> = s.output.iter().map(|l| blanks(l)).collect();
        assert_eq!(got, want, "`{}` prints something else than README.md shows", s.line);
    }
}

#[test]
fn the_readme_family_refuses_a_scene_that_breaks_its_assume() {
    let blocks = blocks();
    let family = &blocks.iter().find(|(info, _)| info == "text").expect("a family file").1;
    let f = hal::family::Family::parse("readme.family", family).unwrap();
    let line =
        family.lines().position(|l| l.starts_with("assume ")).expect("the README's family assumes something") + 1;
    let scene = std::fs::read_to_string(repo().join("examples/scene.json")).unwrap();
    let mut s = hal::scene::Scene::from_json(&scene).unwrap();
    f.check_scene(&s).unwrap();
    s.objects[1].material = hal::scene::Material::Metal;
    let e = f.check_scene(&s).unwrap_err();
    assert_eq!((e.object, e.file.as_str(), e.line), (1, "readme.family", line), "{e}");
    assert!(e.to_string().starts_with("object 1 (large blue metal sphere) is metal"), "{e}");
}

#[test]
fn shown_commands_split_like_a_shell_would() {
    assert_eq!(
        words(r#"hal check --scene a.json "Is the red ball left?""#),
        ["hal", "check", "--scene", "a.json", "Is the red ball left?"]
    );
    let c = commands("$ hal family verify x.family\nok: all\n$ hal describe --scene s.json\ntrue\tA\ntrue\tB\n");
    assert_eq!(c.len(), 2);
    assert_eq!((c[0].args.len(), c[0].output.len(), c[1].output.len()), (3, 1, 2));
    assert_eq!(blanks("true\tPut  the ball"), "true Put the ball");
}
