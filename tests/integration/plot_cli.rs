//! `hal plot` end to end: several runs' metrics on one PNG or SVG chart, and
//! errors that name the file, line and column at fault.

use std::path::Path;
use std::process::Command;

fn metrics(dir: &Path, name: &str, slope: f64) -> std::path::PathBuf {
    let run = dir.join(name);
    std::fs::create_dir_all(&run).unwrap();
    let mut text = String::from(
        "cycle,charts/env_steps,charts/updates,charts/goals_per_episode,charts/eval_goals_per_episode,perf/wall_s\n",
    );
    for c in 0..20 {
        let eval = if c % 5 == 4 { format!("{}", slope * c as f64) } else { "NaN".into() };
        text += &format!("{c},{},{},{},{eval},{}\n", 1000 * (c + 1), 400 * c, 1.0 + slope * c as f64, 10 * c);
    }
    std::fs::write(run.join("metrics.csv"), text).unwrap();
    run
}

fn hal(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hal")).args(args).output().unwrap()
}

#[test]
fn plots_several_runs_to_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    let a = metrics(dir.path(), "language", 0.5);
    let b = metrics(dir.path(), "onehot", 0.1);
    let png = dir.path().join("fig.png");
    let (a, b, p) = (a.to_str().unwrap(), b.to_str().unwrap(), png.to_str().unwrap());
    let out =
        hal(&["plot", a, b, "--out", p, "--smooth", "3", "--hline", "random=1.2", "--labels", "language,one-hot"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("(2 runs)"));
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let info = dec.read_info().unwrap().info().clone();
    assert_eq!((info.width, info.height), (800, 480));

    let svg = dir.path().join("fig.svg");
    let out = hal(&["plot", a, "--column", "eval", "--x", "updates", "--out", svg.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains(">language<") && text.contains("gradient updates"), "{text}");
    assert_eq!(text.matches("<circle").count(), 4, "four evaluated cycles");
    let out = hal(&["plot", a, "--column", "eval", "--xmax", "12000", "--out", svg.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert_eq!(text.matches("<circle").count(), 2, "evaluations at 5,000 and 10,000 steps");
}

#[test]
fn bad_inputs_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let a = metrics(dir.path(), "language", 0.5);
    let a = a.to_str().unwrap();
    let err = |args: &[&str]| {
        let out = hal(args);
        assert!(!out.status.success(), "{args:?} succeeded");
        // miette wraps long messages: compare without whitespace and frame characters
        String::from_utf8_lossy(&out.stderr).chars().filter(|c| !c.is_whitespace() && *c != '│').collect::<String>()
    };
    let has = |e: &str, want: &str| {
        let want: String = want.chars().filter(|c| !c.is_whitespace()).collect();
        assert!(e.contains(&want), "{e} lacks {want}");
    };
    let out = dir.path().join("x.png");
    let out = out.to_str().unwrap();
    has(&err(&["plot", a, "--out", out, "--labels", "a,b"]), "--labels has 2 names for 1 runs");
    has(&err(&["plot", a, "--out", out, "--hline", "random"]), "expected LABEL=Y");
    has(&err(&["plot", a, "--out", &out.replace(".png", ".jpg")]), "must end in .png or .svg");
    let bad = dir.path().join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::write(bad.join("metrics.csv"), "charts/env_steps,charts/goals_per_episode\n100,1\n200,oops\n").unwrap();
    let e = err(&["plot", bad.to_str().unwrap(), "--out", out]);
    has(&e, "metrics.csv:3: `oops` in column `charts/goals_per_episode` is not a number");
    std::fs::write(bad.join("metrics.csv"), "charts/env_steps,charts/goals_per_episode\n100,1\n200,2\n").unwrap();
    let e = err(&["plot", bad.to_str().unwrap(), "--column", "eval", "--out", out]);
    has(&e, "no evaluation figures");
}

#[test]
fn mean_merges_the_runs_of_one_label_into_a_band() {
    let dir = tempfile::tempdir().unwrap();
    let runs: Vec<String> = [("s0", 0.4), ("s1", 0.6), ("flat", 0.1)]
        .iter()
        .map(|(n, slope)| metrics(dir.path(), n, *slope).to_str().unwrap().to_string())
        .collect();
    let svg = dir.path().join("mean.svg");
    let mut args = vec!["plot"];
    args.extend(runs.iter().map(String::as_str));
    args.extend(["--labels", "HAL,HAL,flat", "--mean", "--out", svg.to_str().unwrap()]);
    let out = hal(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains(">HAL (mean ± std, 2 runs)<") && text.contains(">flat (mean ± std, 1 run)<"), "{text}");
    assert_eq!(text.matches("<polygon").count(), 2, "one band per curve");
    args.extend(["--column", "eval"]);
    let out = hal(&args);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--mean draws training curves"));
}

/// A task run plotted against its agent steps (the high level's steps,
/// which count the steps whose sentence named no instruction) rather than
/// its low-level steps; a low-level run has no such axis.
#[test]
fn task_runs_plot_against_agent_steps() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("sac");
    std::fs::create_dir_all(&run).unwrap();
    let mut text = String::from("row,charts/steps,charts/low_steps,charts/updates,charts/success_rate,charts/eval_success_rate,charts/return,charts/eval_return,perf/wall_s\n");
    for r in 0..10 {
        // half the steps push nothing: low-level steps grow at 2.5 per step, not 5
        text += &format!("{r},{},{},{},0.{r},NaN,-900,NaN,{r}\n", 2000 * (r + 1), 5000 * (r + 1), 100 * r);
    }
    std::fs::write(run.join("metrics.csv"), text).unwrap();
    let svg = dir.path().join("sac.svg");
    let (r, s) = (run.to_str().unwrap(), svg.to_str().unwrap());
    let out = hal(&["plot", r, "--metric", "success", "--x", "agent-steps", "--out", s]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("agent steps (high-level steps)"), "{text}");
    // the x ticks reach the 20,000 agent steps, not the 50,000 low-level steps
    assert!(text.contains(">20k<") && !text.contains(">50k<"), "{text}");
    let low = metrics(dir.path(), "low", 0.5);
    let out = hal(&["plot", low.to_str().unwrap(), "--x", "agent-steps", "--out", s]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("agent-steps is for task runs"));
}
