//! The Crafting world through the binary: `hal rollout --world crafting`
//! (the sketch oracle, random actions, a rerun recording), the push world's
//! flags refused by name, and (feature `learn`) the modules, the high level
//! and the flat agent training, resuming and evaluating from the CLI.

use crate::common::{hal, stdout};
#[cfg(any(feature = "rerun", feature = "learn"))]
use std::path::PathBuf;
use std::process::Output;

fn stderr_of_failure(o: &Output) -> String {
    assert!(!o.status.success(), "should have failed: {}", String::from_utf8_lossy(&o.stdout));
    String::from_utf8_lossy(&o.stderr).split_whitespace().filter(|w| *w != "│").collect::<Vec<_>>().join(" ")
}

#[cfg(any(feature = "rerun", feature = "learn"))]
fn tmp(name: &str) -> PathBuf {
    crate::common::tmp("crafting-cli", name)
}

#[test]
fn the_sketch_oracle_finishes_tasks_and_random_actions_do_not() {
    let out = stdout(&hal(&["rollout", "--world", "crafting", "--policy", "sketch", "--episodes", "20"]));
    assert!(out.contains("sketch policy, crafting world: 20 of 20 episodes done (100 %)"), "{out}");
    assert!(out.contains("task gem: done in"), "every task in turn: {out}");
    let out =
        stdout(&hal(&["rollout", "--world", "crafting", "--policy", "random", "--task", "gem", "--episodes", "10"]));
    assert!(out.contains("random policy, crafting world: 0 of 10 episodes done"), "{out}");
    // the same seed, the same episode
    let a = stdout(&hal(&["rollout", "--world", "crafting", "--task", "bed", "--seed", "9", "--episodes", "3"]));
    let b = stdout(&hal(&["rollout", "--world", "crafting", "--task", "bed", "--seed", "9", "--episodes", "3"]));
    assert_eq!(a, b);
}

#[test]
fn bad_crafting_inputs_are_named() {
    let e = stderr_of_failure(&hal(&["rollout", "--world", "crafting", "--task", "sword"]));
    assert!(e.contains("--task sword is not a crafting task") && e.contains("plank"), "{e}");
    let e = stderr_of_failure(&hal(&["rollout", "--world", "crafting", "--policy", "high"]));
    assert!(e.contains("not a crafting policy"), "{e}");
    let e = stderr_of_failure(&hal(&["rollout", "--policy", "sketch"]));
    assert!(e.contains("add --world crafting"), "{e}");
}

#[cfg(feature = "rerun")]
#[test]
fn a_crafting_rollout_records_to_rerun() {
    let d = tmp("rrd");
    let rrd = d.join("craft.rrd");
    let out = stdout(&hal(&[
        "rollout",
        "--world",
        "crafting",
        "--task",
        "gold",
        "--episodes",
        "2",
        "--rerun",
        rrd.to_str().unwrap(),
    ]));
    assert!(out.contains("2 of 2 episodes done"), "{out}");
    let bytes = std::fs::read(&rrd).unwrap();
    assert!(bytes.len() > 10_000, "{} bytes", bytes.len());
    assert_eq!(&bytes[..4], b"RRF2", "a rerun recording");
    std::fs::remove_dir_all(&d).unwrap();
}

#[cfg(feature = "learn")]
#[test]
fn the_crafting_learners_train_resume_and_evaluate_from_the_cli() {
    let d = tmp("learn");
    let low = d.join("low");
    let l = low.to_str().unwrap();
    let out = stdout(&hal(&["train", "low", "--world", "crafting", "--steps", "600", "--out", l, "--quiet"]));
    assert!(out.contains("crafting modules (one shared network"), "{out}");
    assert!(out.contains("final: the sketches with the learnt modules succeed"), "{out}");
    for f in ["config.toml", "metrics.csv", "learning_curve.png", "checkpoint/state.json"] {
        assert!(low.join(f).exists(), "{f}");
    }
    // resuming a finished run does nothing; --steps extends it
    let out = stdout(&hal(&["train", "low", "--world", "crafting", "--out", l, "--quiet"]));
    assert!(out.contains("resuming") && out.contains("nothing to do"), "{out}");
    let out = stdout(&hal(&["train", "low", "--world", "crafting", "--steps", "1000", "--out", l, "--quiet"]));
    assert!(out.contains("steps     1000"), "{out}");
    // the extension is written down, ε's decay kept where it was in steps (9 % of 600 = 5.4 % of 1000)
    let cfg = hal::learn::crafting::CraftRunConfig::load(&low.join("config.toml")).unwrap();
    assert_eq!(cfg.schedule.total_steps, 1000);
    assert!((cfg.dqn.eps_fraction - 0.054).abs() < 1e-9, "{}", cfg.dqn.eps_fraction);
    let out = stdout(&hal(&["eval", "low", "--world", "crafting", "--checkpoint", l, "--episodes", "2"]));
    assert!(out.contains("learnt modules") && out.contains("gem") && out.contains("mean"), "{out}");
    assert!(out.contains("each module alone") && out.contains("get_gold") && out.contains("make2"), "{out}");

    let high = d.join("high");
    let h = high.to_str().unwrap();
    let out = stdout(&hal(&[
        "train", "high", "--world", "crafting", "--task", "plank", "--low", l, "--steps", "200", "--out", h, "--quiet",
    ]));
    assert!(out.contains("crafting high on plank, 8 actions"), "{out}");
    let out = stdout(&hal(&["eval", "high", "--world", "crafting", "--checkpoint", h, "--episodes", "5"]));
    assert!(out.contains("crafting high on plank: success"), "{out}");
    // evaluation reads the policy, not the replay: a run shipped without it evaluates the same
    std::fs::remove_file(high.join("checkpoint/replay.bin")).unwrap();
    let again = stdout(&hal(&["eval", "high", "--world", "crafting", "--checkpoint", h, "--episodes", "5"]));
    assert_eq!(again, out);
    // --failures writes down the failed ones of the same episodes, step by step
    let out = stdout(&hal(&[
        "eval",
        "high",
        "--world",
        "crafting",
        "--checkpoint",
        h,
        "--episodes",
        "5",
        "--epsilon",
        "1",
        "--failures",
        "2",
    ]));
    let line = out.lines().find(|l| l.contains(" of 5 episodes failed; the first ")).expect("a failures line");
    let n: usize = line.split(' ').next().unwrap().parse().unwrap();
    let success: f64 = out.split("success ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert_eq!(n, 5 - (success / 20.0).round() as usize, "the traced episodes are the evaluated ones: {out}");
    assert_eq!(out.matches("held at the end: ").count(), n.min(2), "{out}");
    // a Crafting run without --world crafting: the error names the flag
    let e = stderr_of_failure(&hal(&["eval", "high", "--checkpoint", h, "--failures", "2"]));
    assert!(e.contains("is a Crafting-world run") && e.contains("--world crafting"), "{e}");
    let e = stderr_of_failure(&hal(&["eval", "high", "--checkpoint", h, "--random", "--open"]));
    assert!(e.contains("--open is the crafting world's") && e.contains("keeps its own mask"), "{e}");
    let out = stdout(&hal(&["eval", "high", "--world", "crafting", "--random", "--task", "rope", "--episodes", "5"]));
    assert!(out.contains("random modules (scripted, T′ = 5) on rope"), "{out}");

    let flat = d.join("flat");
    let f = flat.to_str().unwrap();
    let out = stdout(&hal(&[
        "train", "flat", "--world", "crafting", "--task", "stick", "--steps", "300", "--out", f, "--quiet",
    ]));
    assert!(out.contains("crafting flat on stick, 5 actions"), "{out}");
    let out = stdout(&hal(&["eval", "flat", "--world", "crafting", "--checkpoint", f, "--episodes", "5"]));
    assert!(out.contains("crafting flat on stick: success"), "{out}");

    let e = stderr_of_failure(&hal(&["train", "low", "--world", "crafting", "--backend", "rapier"]));
    assert!(e.contains("--backend is the push world's"), "{e}");
    let e = stderr_of_failure(&hal(&["train", "flat", "--world", "crafting", "--low", l]));
    assert!(e.contains("--low is for `hal train high`"), "{e}");
    let e = stderr_of_failure(&hal(&[
        "train",
        "high",
        "--world",
        "crafting",
        "--task",
        "sword",
        "--out",
        d.join("x").to_str().unwrap(),
    ]));
    assert!(e.contains("`sword` is not a crafting task"), "{e}");
    assert!(!d.join("x").exists(), "a bad task leaves no run directory");
    let e = stderr_of_failure(&hal(&["train", "low", "--steps", "10"]));
    assert!(e.contains("--steps and --net are the crafting world's"), "{e}");
    std::fs::remove_dir_all(&d).unwrap();
}
