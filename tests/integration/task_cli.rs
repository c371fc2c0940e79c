//! The task commands through the binary: `hal task list | show | check`,
//! located errors in a user's task file, and (feature `learn`) the high-level
//! and flat agents training, resuming, evaluating and recording from the CLI.

use crate::common::{hal, stdout};
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    crate::common::tmp("task-cli", name)
}

const ORDERED: &str = r#"{"objects": [
  {"color": "red",    "shape": "sphere", "size": "large", "material": "rubber", "position": [ 0.40, 0.10, 0.13]},
  {"color": "blue",   "shape": "sphere", "size": "large", "material": "rubber", "position": [ 0.20, 0.10, 0.13]},
  {"color": "green",  "shape": "sphere", "size": "large", "material": "rubber", "position": [ 0.00, 0.20, 0.13]},
  {"color": "purple", "shape": "sphere", "size": "large", "material": "rubber", "position": [-0.20, 0.10, 0.13]},
  {"color": "cyan",   "shape": "sphere", "size": "large", "material": "rubber", "position": [-0.40, 0.30, 0.13]}
]}"#;

#[test]
fn list_show_and_check() {
    let list = stdout(&hal(&["task", "list"]));
    assert_eq!(list.lines().count(), 6, "{list}");
    assert!(list.starts_with("object_arrangement\tstandard\t"), "{list}");
    let show = stdout(&hal(&["task", "show", "object_arrangement"]));
    assert!(show.contains("10 constraints, 10 parts on 5 objects, 6 distinct"), "{show}");
    assert!(show.contains("(same as (4))"), "{show}");

    let d = tmp("check");
    let scene = d.join("ordered.json");
    std::fs::write(&scene, ORDERED).unwrap();
    let s = scene.to_str().unwrap();
    let json = stdout(&hal(&["task", "check", "object_ordering", "--scene", s, "--json"]));
    let v: serde_json::Value = serde_json::from_str(json.trim()).unwrap();
    assert_eq!(v["task"], "object_ordering");
    assert_eq!(v["all"], true);
    assert_eq!(v["constraints"].as_array().unwrap().len(), 4);
    assert_eq!(v["constraints"][0]["text"], "left_of(blue ball, red ball, margin 0.01, max_dy 0.4)");
    assert!(v["constraints"].as_array().unwrap().iter().all(|c| c["holds"] == true));
    let text = stdout(&hal(&["task", "check", "object_sorting", "--scene", s]));
    assert!(text.lines().last().unwrap().starts_with("all: false"), "{text}");
    let v: serde_json::Value =
        serde_json::from_str(stdout(&hal(&["task", "check", "object_arrangement", "--scene", s, "--json"])).trim())
            .unwrap();
    assert_eq!(v["all"], false);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_bad_task_file_is_located() {
    let d = tmp("bad");
    let f = d.join("bad.task");
    std::fs::write(&f, "task bad\nconstraint \"There is a red ball; are there any blu balls left of it?\"\n").unwrap();
    let o = hal(&["task", "show", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.task:2:") && err.contains("blu"), "{err}");
    let o = hal(&["task", "check", "object_ordering", "--scene", d.join("missing.json").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.json"));
    let o = hal(&["task", "show", "no_such_task"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("neither a shipped task"));
    std::fs::remove_dir_all(&d).unwrap();
}

/// The (success rate, return) of every greedy check in a task run's metrics.
#[cfg(feature = "learn")]
fn metrics_checks(p: &std::path::Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(p).unwrap();
    let col = |name: &str| text.lines().next().unwrap().split(',').position(|c| c == name).unwrap();
    let (s, r) = (col("charts/eval_success_rate"), col("charts/eval_return"));
    let rows = text.lines().skip(1).map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect::<Vec<_>>());
    rows.filter(|v| !v[s].is_nan()).map(|v| (v[s], v[r])).collect()
}

#[cfg(feature = "learn")]
fn lines_of(p: &std::path::Path) -> usize {
    std::fs::read_to_string(p).unwrap().lines().count()
}

/// A low level of a few cycles, then HAL and flat agents through every
/// command: train, resume after the run stopped, evaluate, random baselines,
/// and a recorded rollout.
#[cfg(feature = "learn")]
#[test]
fn high_and_flat_agents_train_resume_evaluate_and_record() {
    let d = tmp("agents");
    let low = d.join("low");
    let (l, high, flat) = (low.to_str().unwrap(), d.join("high"), d.join("flat"));
    stdout(&hal(&[
        "train",
        "low",
        "--preset",
        "quick",
        "--cycles",
        "2",
        "--backend",
        "kinematic",
        "--out",
        l,
        "--quiet",
    ]));
    let h = high.to_str().unwrap();
    let common = ["--preset", "quick", "--backend", "kinematic", "--task", "object_sorting", "--quiet"];
    let mut args = vec!["train", "high", "--low", l, "--steps", "300", "--out", h];
    args.extend(common);
    let out = stdout(&hal(&args));
    assert!(out.contains("agent high, task object_sorting"), "{out}");
    assert!(out.contains("final: success"), "{out}");
    for f in ["config.toml", "metrics.csv", "learning_curve.png", "return_curve.svg", "checkpoint/online.safetensors"] {
        assert!(high.join(f).exists(), "{f}");
    }
    let rows = lines_of(&high.join("metrics.csv"));
    // resumed with a larger budget: it continues from its checkpoint
    let out = stdout(&hal(&["train", "high", "--out", h, "--steps", "600", "--quiet"]));
    assert!(out.starts_with("resuming"), "{out}");
    assert!(lines_of(&high.join("metrics.csv")) > rows);
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(high.join("checkpoint/state.json")).unwrap()).unwrap();
    assert!(state["steps"].as_u64().unwrap() >= 600);

    let e = stdout(&hal(&["eval", "high", "--checkpoint", h, "--episodes", "2"]));
    assert!(
        e.starts_with("success rate") && e.contains("the trained policy") && e.contains("the low level (ε 0) reached"),
        "{e}"
    );
    // --failures: the same episodes (the same figures), then each failed one step by step
    let traced = stdout(&hal(&["eval", "high", "--checkpoint", h, "--episodes", "2", "--failures", "5"]));
    let (head, failures) = traced.split_once("\n\n").unwrap();
    let figures = |s: &str| s.rsplit_once(" (").map(|(a, _)| a.to_string()).unwrap();
    assert_eq!(figures(head), figures(&e));
    let failed: usize = failures.split_whitespace().next().unwrap().parse().unwrap();
    let shown: Vec<&str> = failures.lines().filter(|l| l.starts_with("seed ")).collect();
    assert_eq!(shown.len(), failed.min(5), "{failures}");
    for l in &shown {
        assert!(l.contains("low-level steps): \"") && (l.contains(" ✓") || l.contains(" ✗")), "{l}");
    }
    if failed > 0 {
        assert!(failures.contains("constraint parts held; unmet: "), "{failures}");
    }
    // --low-epsilon overrides the run's, is said, and is refused out of range or for a flat agent
    let noisy = stdout(&hal(&["eval", "high", "--checkpoint", h, "--episodes", "2", "--low-epsilon", "0.5"]));
    assert!(noisy.contains("the low level (ε 0.5) reached"), "{noisy}");
    let o = hal(&["eval", "high", "--checkpoint", h, "--low-epsilon", "1.5"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("--low-epsilon 1.5 must be in [0, 1]"));
    // the evaluation reads the policy, not the replay: without it, the same figures (all but the time)
    std::fs::remove_file(high.join("checkpoint/replay.bin")).unwrap();
    let again = stdout(&hal(&["eval", "high", "--checkpoint", h, "--episodes", "2"]));
    assert_eq!(figures(&again), figures(&e));
    let r = stdout(&hal(&[
        "eval",
        "high",
        "--random",
        "--task",
        "object_ordering",
        "--low",
        l,
        "--episodes",
        "2",
        "--backend",
        "kinematic",
    ]));
    assert!(r.contains("uniform random actions") && r.contains("task object_ordering"), "{r}");

    let f = flat.to_str().unwrap();
    let mut args = vec!["train", "flat", "--steps", "1000", "--out", f];
    args.extend(common);
    let out = stdout(&hal(&args));
    assert!(out.contains("agent flat") && out.contains("40 actions"), "{out}");
    let e = stdout(&hal(&["eval", "flat", "--checkpoint", f, "--episodes", "1", "--failures", "1"]));
    assert!(e.contains("agent flat"), "{e}");
    if e.contains("1 of 1 episodes failed") {
        // a flat agent's steps are pushes, with no instruction to mark
        let l = e.lines().find(|l| l.starts_with("seed ")).unwrap();
        assert!(l.contains("\"push object ") && !l.contains(" ✓") && !l.contains(" ✗"), "{l}");
    }
    let o = hal(&["eval", "flat", "--checkpoint", f, "--low-epsilon", "0.1"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("a flat agent has no low level"));
    // the flat agent takes no low level, and a config of the other agent is refused
    let o = hal(&[
        "train",
        "flat",
        "--task",
        "object_sorting",
        "--low",
        l,
        "--steps",
        "10",
        "--out",
        d.join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let o = hal(&[
        "train",
        "high",
        "--config",
        "configs/flat_standard.toml",
        "--low",
        l,
        "--out",
        d.join("y").to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("agent = flat"), "{}", String::from_utf8_lossy(&o.stderr));

    #[cfg(feature = "rerun")]
    {
        let rrd = d.join("high.rrd");
        let out = stdout(&hal(&[
            "rollout",
            "--task",
            "object_sorting",
            "--policy",
            "high",
            "--checkpoint",
            h,
            "--episodes",
            "1",
            "--backend",
            "kinematic",
            "--rerun",
            rrd.to_str().unwrap(),
        ]));
        assert!(out.contains("the trained high agent on object_sorting"), "{out}");
        assert!(std::fs::metadata(&rrd).unwrap().len() > 1000);
    }
    std::fs::remove_dir_all(&d).unwrap();
}

/// The low level shipped in `models/` loads without its replay buffer, still
/// follows instructions, and a high level trained over it with the
/// open-instruction mask keeps the masks in its checkpoint and resumes.
#[cfg(feature = "learn")]
#[test]
fn the_shipped_low_level_serves_a_masked_high_level() {
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/low-protocol-rapier-s1");
    let e = stdout(&hal(&["eval", "low", "--checkpoint", model, "--episodes", "5", "--backend", "kinematic"]));
    let goals: f64 = e
        .rsplit("goals per episode: ")
        .next()
        .and_then(|t| t.split_whitespace().next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("{e}"));
    assert!(goals > 10.0, "the shipped low level reaches {goals} goals per episode: {e}");
    let d = tmp("masked");
    let h = d.join("high");
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/high_standard_open.toml");
    let args = ["train", "high", "--config", cfg, "--task", "object_sorting", "--low", model, "--backend", "kinematic"];
    let mut first = args.to_vec();
    first.extend(["--steps", "2500", "--out", h.to_str().unwrap(), "--quiet"]);
    let out = stdout(&hal(&first));
    assert!(out.contains("final: success"), "{out}");
    assert!(h.join("checkpoint/masks.bin").exists(), "the next-state masks are checkpointed");
    let out = stdout(&hal(&["train", "high", "--out", h.to_str().unwrap(), "--steps", "3000", "--quiet"]));
    assert!(out.starts_with("resuming"), "{out}");
    let r = stdout(&hal(&["eval", "high", "--checkpoint", h.to_str().unwrap(), "--episodes", "2", "--random"]));
    assert!(r.contains("uniform random actions"), "{r}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[cfg(feature = "learn")]
#[test]
fn the_diverse_tasks_train_over_a_diverse_low_level() {
    let d = tmp("diverse");
    let low = d.join("low");
    let l = low.to_str().unwrap();
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/low_diverse.toml");
    let quick = ["--preset", "quick", "--backend", "kinematic", "--quiet"];
    let mut args = vec!["train", "low", "--config", cfg, "--cycles", "2", "--out", l];
    args.extend(quick);
    let out = stdout(&hal(&args));
    assert!(out.contains("240 training meanings"), "{out}");
    // --setting without --task picks the setting's ordering task; I is the low level's 240 instructions
    let h = d.join("high");
    let mut args =
        vec!["train", "high", "--setting", "diverse", "--low", l, "--steps", "200", "--out", h.to_str().unwrap()];
    args.extend(quick);
    let out = stdout(&hal(&args));
    assert!(out.contains("task color_ordering") && out.contains("240 actions"), "{out}");
    // a task of the other setting is refused, naming both
    let refused = d.join("refused");
    let r = refused.to_str().unwrap();
    let mut args = vec!["train", "flat", "--setting", "diverse", "--task", "object_sorting", "--out", r];
    args.extend(quick);
    let o = hal(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("object_sorting is set in the standard setting") && err.contains("diverse"), "{err}");
    // a diverse task over the standard low level is refused too
    let std_low = d.join("std-low");
    let mut args = vec!["train", "low", "--cycles", "1", "--out", std_low.to_str().unwrap()];
    args.extend(quick);
    stdout(&hal(&args));
    let mut args = vec!["train", "high", "--task", "shape_ordering", "--low", std_low.to_str().unwrap(), "--out", r];
    args.extend(quick);
    let o = hal(&args);
    assert!(String::from_utf8_lossy(&o.stderr).contains("standard setting"), "{o:?}");
    assert!(!refused.exists(), "a refused run leaves no run directory");
    std::fs::remove_dir_all(&d).unwrap();
}

/// HAL over the scripted oracle (`--low-policy oracle`): random
/// instructions are carried out more often than by the learned low level
/// of the same instruction set, a high level trains over the oracle, its
/// configuration keeps the choice, and its evaluation uses the oracle again.
#[cfg(feature = "learn")]
#[test]
fn a_high_level_trains_and_evaluates_over_the_oracle() {
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/low-protocol-rapier-s1");
    let reached = |e: &str| -> f64 {
        e.split(") reached ")
            .nth(1)
            .and_then(|t| t.split_whitespace().next())
            .and_then(|t| t.parse().ok())
            .unwrap_or_else(|| panic!("{e}"))
    };
    let random = ["eval", "high", "--random", "--task", "object_sorting", "--low", model, "--backend", "kinematic"];
    let mut args = random.to_vec();
    args.extend(["--episodes", "3"]);
    let learned = stdout(&hal(&args));
    args.extend(["--low-policy", "oracle"]);
    let oracle = stdout(&hal(&args));
    assert!(oracle.contains("the oracle low level (ε 0) reached"), "{oracle}");
    assert!(!learned.contains("oracle"), "{learned}");
    assert!(
        reached(&oracle) > reached(&learned),
        "the oracle reaches more random instructions than the learned low level:\n{oracle}\n{learned}"
    );
    let d = tmp("oracle");
    let h = d.join("high");
    let hs = h.to_str().unwrap();
    let mut args = vec!["train", "high", "--preset", "quick", "--task", "object_sorting", "--low", model];
    args.extend(["--low-policy", "oracle", "--backend", "kinematic", "--steps", "300", "--out", hs, "--quiet"]);
    let out = stdout(&hal(&args));
    assert!(out.contains("low level the scripted oracle over the instructions of"), "{out}");
    let cfg = std::fs::read_to_string(h.join("config.toml")).unwrap();
    assert!(cfg.contains("low_policy = \"oracle\""), "{cfg}");
    let out = stdout(&hal(&["train", "high", "--out", hs, "--steps", "400", "--quiet"]));
    assert!(out.starts_with("resuming") && out.contains("scripted oracle"), "{out}");
    let e = stdout(&hal(&["eval", "high", "--checkpoint", hs, "--episodes", "2"]));
    assert!(e.contains("the oracle low level"), "{e}");
    // the flat agent has no low level to replace
    let f = d.join("flat");
    let o = hal(&["train", "flat", "--preset", "quick", "--low-policy", "oracle", "--out", f.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("--low-policy is for `hal train high`"), "{o:?}");
    assert!(!f.exists(), "a refused run leaves no run directory");
    std::fs::remove_dir_all(&d).unwrap();
}

/// The grounded Q-network through the commands: a config with `net =
/// "grounded"` over the diverse oracle trains (with updates), resumes from
/// its checkpoint and evaluates; a flat agent is refused it.
#[cfg(feature = "learn")]
#[test]
fn the_grounded_network_trains_resumes_and_evaluates() {
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/low-diverse-protocol-rapier-s0");
    let shipped =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/high_diverse_oracle_grounded.toml"));
    let small = shipped
        .unwrap()
        .replace("learning_starts = 20", "learning_starts = 1")
        .replace("batch_size = 256", "batch_size = 16")
        .replace("log_every = 20", "log_every = 2")
        .replace("checkpoint_every = 100", "checkpoint_every = 2")
        .replace("eval_every = 100", "eval_every = 2")
        .replace("eval_episodes = 10", "eval_episodes = 1");
    assert!(
        small.contains("net = \"grounded\"")
            && small.contains("learning_starts = 1")
            && small.contains("eval_every = 2"),
        "{small}"
    );
    let d = tmp("grounded");
    let cfg = d.join("grounded.toml");
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(&cfg, &small).unwrap();
    let h = d.join("high");
    let hs = h.to_str().unwrap();
    let args =
        ["train", "high", "--config", cfg.to_str().unwrap(), "--low", model, "--steps", "250", "--out", hs, "--quiet"];
    let out = stdout(&hal(&args));
    assert!(out.contains("final: success"), "{out}");
    let metrics = std::fs::read_to_string(h.join("metrics.csv")).unwrap();
    let updates: Vec<u64> = metrics.lines().skip(1).map(|l| l.split(',').nth(4).unwrap().parse().unwrap()).collect();
    assert!(updates.last().copied().unwrap_or(0) > 0, "it learned: {metrics}");
    assert!(h.join("checkpoint/online.safetensors").exists());
    let out = stdout(&hal(&["train", "high", "--out", hs, "--steps", "450", "--quiet"]));
    assert!(out.starts_with("resuming") && out.contains("final: success"), "{out}");
    let e = stdout(&hal(&["eval", "high", "--checkpoint", hs, "--episodes", "2"]));
    assert!(e.contains("success rate") && e.contains("the trained policy"), "{e}");
    // the best greedy check is kept as a run directory without its replay, and evaluates
    assert!(out.contains("best greedy check:"), "{out}");
    let best: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(h.join("best/best.json")).unwrap()).unwrap();
    let checks: Vec<(f64, f64)> = metrics_checks(&h.join("metrics.csv"));
    assert!(!checks.is_empty(), "the config evaluates");
    let top = checks.iter().map(|c| c.0).fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(best["success_rate"].as_f64().unwrap(), top, "{checks:?}");
    assert!(h.join("best/checkpoint/online.safetensors").exists() && !h.join("best/checkpoint/replay.bin").exists());
    let bs = h.join("best");
    let e = stdout(&hal(&["eval", "high", "--checkpoint", bs.to_str().unwrap(), "--episodes", "2"]));
    assert!(e.contains("success rate") && e.contains("the trained policy"), "{e}");
    let flat = small.replace("agent = \"high\"", "agent = \"flat\"").replace("low_policy = \"oracle\"", "");
    std::fs::write(&cfg, flat).unwrap();
    let f = d.join("flat");
    let o = hal(&["train", "flat", "--config", cfg.to_str().unwrap(), "--out", f.to_str().unwrap(), "--quiet"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("grounded"), "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}

/// SAC over a sentence generator, through every command: a generator of a
/// few steps on the standard family, SAC over the shipped low level, a
/// resume, the deterministic policy and random latents evaluated, and a
/// recorded rollout.
#[cfg(feature = "learn")]
#[test]
fn sac_over_the_generator_trains_resumes_evaluates_and_records() {
    let d = tmp("sac");
    let gen = d.join("gen");
    let g = gen.to_str().unwrap();
    stdout(&hal(&["train", "generator", "--family", "clevr_standard", "--steps", "10", "--out", g, "--quiet"]));
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/low-protocol-rapier-s1");
    let sac = d.join("sac");
    let s = sac.to_str().unwrap();
    let run = ["train", "high", "--algo", "sac", "--generator", g, "--low", model, "--task", "object_sorting"];
    let mut args = run.to_vec();
    args.extend(["--preset", "quick", "--backend", "kinematic", "--steps", "550", "--out", s, "--quiet"]);
    let out = stdout(&hal(&args));
    assert!(out.contains("SAC over the sentence generator") && out.contains("[−1, 1]^10"), "{out}");
    assert!(out.contains("final: success") && out.contains("uniform random latents"), "{out}");
    for f in ["metrics.csv", "learning_curve.png", "checkpoint/actor.safetensors", "checkpoint/actions.bin"] {
        assert!(sac.join(f).exists(), "{f}");
    }
    let header = std::fs::read_to_string(sac.join("metrics.csv")).unwrap();
    assert!(header.starts_with("row,") && header.contains("sac/alpha") && header.contains("sentences/goal_rate"));
    let out = stdout(&hal(&["train", "high", "--out", s, "--steps", "650", "--quiet"]));
    assert!(out.starts_with("resuming") && out.contains("final: success"), "{out}");
    let e = stdout(&hal(&["eval", "high", "--checkpoint", s, "--episodes", "2"]));
    assert!(e.contains("the trained policy (deterministic)") && e.contains("named an instruction"), "{e}");
    let e = stdout(&hal(&["eval", "high", "--checkpoint", s, "--episodes", "2", "--random"]));
    assert!(e.contains("uniform random latents"), "{e}");
    // SAC needs a generator, and samples its replay uniformly
    let (x, y) = (d.join("x"), d.join("y"));
    let mut args = run[..2].to_vec();
    args.extend(["--algo", "sac", "--low", model, "--out", x.to_str().unwrap()]);
    let o = hal(&args);
    assert!(String::from_utf8_lossy(&o.stderr).contains("--generator"), "{o:?}");
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/high_diverse.toml");
    let mut args = run.to_vec();
    args.extend(["--config", cfg, "--out", y.to_str().unwrap()]);
    let o = hal(&args);
    assert!(String::from_utf8_lossy(&o.stderr).contains("replay.prioritized"), "{o:?}");
    #[cfg(feature = "rerun")]
    {
        let rrd = d.join("sac.rrd");
        let args = ["rollout", "--task", "object_sorting", "--policy", "high", "--checkpoint", s, "--episodes", "1"];
        let out = stdout(&hal(&[&args[..], &["--backend", "kinematic", "--rerun", rrd.to_str().unwrap()]].concat()));
        assert!(out.contains("the trained SAC high level on object_sorting"), "{out}");
        assert!(std::fs::metadata(&rrd).unwrap().len() > 1000);
    }
    std::fs::remove_dir_all(&d).unwrap();
}

/// The task file of the README's "Tasks and the hierarchy" section parses and
/// means what the text says.
#[test]
fn the_readme_task_example_parses() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let section = &readme[readme.find("## Tasks and the hierarchy").expect("the README section")..];
    let block = &section[section.find("```text\n").unwrap() + 8..];
    let block = &block[..block.find("```").unwrap()];
    let t = hal::task::Task::parse("README.md", block).unwrap_or_else(|e| panic!("{e:?}"));
    assert_eq!((t.name.as_str(), t.constraints.len(), t.reset.tries), ("pair", 3, 50));
    assert_eq!((t.reward_success, t.reward_otherwise, t.end_on_success), (0.0, -10.0, true));
}
