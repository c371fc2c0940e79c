"""A Ray Tune sweep over ``hal train low``: seeds and configurations as trials, one table out.

Each trial runs the CLI (``hal train low ... --out <trial dir>``) as a subprocess,
reports every row of the run's ``metrics.csv`` to Tune as the run writes it,
and the driver gathers all trials' rows into one CSV with the trial's
configuration in its first columns. The rows travel through Tune's results, not
through a shared file system, so the same script works on one machine and on
a cluster.

    # a local Ray cluster on this machine, two seeds x two encoders, tiny budget:
    python examples/python/sweep.py --hal /path/to/hal --seeds 0 1 --encoders language bow \\
        --preset quick --cycles 2 --out runs/sweep.csv

    # on a cluster: start Ray on every machine (`ray start --head` on one,
    # `ray start --address <head>:6379` on the others), make the hal binary
    # (built with the learn feature) available at the same path on every node,
    # then from any node:
    python examples/python/sweep.py --address auto --hal /shared/bin/hal --seeds 0 1 2 3 ...

The binary is the one ``cargo build --release`` makes (``target/release/hal``);
``--hal`` or ``$HAL_BIN`` names it. Each trial gets ``--cpus-per-trial`` CPUs
(``OMP_NUM_THREADS`` is set to match, for libtorch).
"""

from __future__ import annotations

import argparse
import csv
import io
import itertools
import os
import pathlib
import subprocess
import sys
import time


def parse_args():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--hal", default=os.environ.get("HAL_BIN", "target/release/hal"), help="the hal binary ($HAL_BIN)")
    p.add_argument("--address", default=None, help="a Ray cluster to join (`auto`, `ray://host:10001`); default: a local one")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    p.add_argument("--encoders", nargs="+", default=["language"], help="hal train low --encoder values")
    p.add_argument("--backends", nargs="+", default=["kinematic"])
    p.add_argument("--config", default=None, help="a training config (TOML), passed to every trial")
    p.add_argument("--preset", default="quick")
    p.add_argument("--cycles", type=int, default=2)
    p.add_argument("--cpus-per-trial", type=float, default=1)
    p.add_argument("--out", default="runs/sweep.csv", help="the combined table (CSV)")
    p.add_argument("--storage", default=None, help="Ray Tune's storage path (default ~/ray_results)")
    return p.parse_args()


def read_metrics(path: pathlib.Path):
    """The rows of a metrics.csv written so far (a partial last line is left for later)."""
    if not path.exists():
        return []
    text = path.read_text()
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = list(csv.DictReader(io.StringIO(text)))
    return [{k: _number(v) for k, v in r.items()} for r in rows]


def _number(v):
    try:
        f = float(v)
        return int(f) if f.is_integer() and "." not in v and "e" not in v.lower() else f
    except (TypeError, ValueError):
        return v


def trial(config):
    """One Tune trial: a `hal train low` run, its metrics reported row by row."""
    from ray import tune

    out = pathlib.Path(tune.get_context().get_trial_dir()) / "run"
    cmd = [config["hal"], "train", "low", "--preset", config["preset"], "--cycles", str(config["cycles"]),
           "--seed", str(config["seed"]), "--encoder", config["encoder"], "--backend", config["backend"],
           "--out", str(out), "--quiet"]
    if config["config"]:
        cmd += ["--config", config["config"]]
    env = dict(os.environ, OMP_NUM_THREADS=str(max(1, int(config["cpus"]))))
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    reported, log = 0, []
    while True:
        line = proc.stdout.readline()
        if line:
            log.append(line)
        rows = read_metrics(out / "metrics.csv")
        for row in rows[reported:]:
            tune.report(dict(row, returncode=None))
        reported = len(rows)
        if not line and proc.poll() is not None:
            break
    rows = read_metrics(out / "metrics.csv")
    for row in rows[reported:]:
        tune.report(dict(row, returncode=None))
    if proc.returncode != 0:
        raise RuntimeError(f"`{' '.join(cmd)}` failed ({proc.returncode}):\n{''.join(log[-30:])}")


def main():
    args = parse_args()
    hal = pathlib.Path(args.hal).resolve()
    if not hal.is_file():
        sys.exit(f"no hal binary at {hal}: build it (cargo build --release) or pass --hal / set HAL_BIN")

    import ray
    from ray import tune

    ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
    grid = list(itertools.product(args.backends, args.encoders, args.seeds))
    space = {
        "hal": str(hal),
        "preset": args.preset,
        "cycles": args.cycles,
        "config": str(pathlib.Path(args.config).resolve()) if args.config else None,
        "cpus": args.cpus_per_trial,
        "backend": tune.grid_search(args.backends),
        "encoder": tune.grid_search(args.encoders),
        "seed": tune.grid_search(args.seeds),
    }
    start = time.time()
    tuner = tune.Tuner(
        tune.with_resources(trial, {"cpu": args.cpus_per_trial}),
        param_space=space,
        run_config=tune.RunConfig(name=f"hal-sweep-{int(start)}", storage_path=args.storage, verbose=1),
    )
    results = tuner.fit()

    # one table: the trial's configuration, then every metrics.csv row it reported
    table, failed = [], []
    for r in results:
        if r.error:
            failed.append((r.config, r.error))
            continue
        df = r.metrics_dataframe
        keep = [c for c in df.columns if not c.startswith(("config/", "time_", "timestamp", "date", "hostname",
                                                            "node_ip", "pid", "training_iteration", "trial_id",
                                                            "done", "checkpoint_dir_name", "returncode",
                                                            "iterations_since_restore"))]
        for row in df[keep].to_dict("records"):
            table.append({"backend": r.config["backend"], "encoder": r.config["encoder"], "seed": r.config["seed"], **row})
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if table:
        columns = list(dict.fromkeys(k for row in table for k in row))
        with out.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=columns)
            w.writeheader()
            w.writerows(table)
    print(f"\n{len(grid)} trials ({len(failed)} failed) in {time.time() - start:.0f} s; "
          f"{len(table)} metrics rows -> {out}")
    # the last row of each trial, side by side
    last = {}
    for row in table:
        last[(row["backend"], row["encoder"], row["seed"])] = row
    for (backend, encoder, seed), row in sorted(last.items()):
        print(f"  {backend:>9} {encoder:>10} seed {seed}: cycle {row.get('cycle')}, "
              f"goals per training episode {row.get('charts/goals_per_episode')}, "
              f"evaluation {row.get('charts/eval_goals_per_episode')}, {row.get('charts/env_steps')} env steps")
    for config, error in failed:
        print(f"  FAILED {config['backend']}/{config['encoder']}/seed {config['seed']}: {error}")
    if failed:
        sys.exit(1)


if __name__ == "__main__":
    main()
