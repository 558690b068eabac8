"""How an ablation sweep scales with workers, locally and on Ray, and what Ray adds per run.

Eight short cells (the conveyor application on MuJoCo: Q-learning and SARSA x four learning
rates, 4 training transitions, 2 evaluation scenarios with a random baseline, the IK arm), one
seed, swept by ``manipipe ablate`` four times: local with 1 and 2 workers, Ray with 1 and 2. Each
sweep's wall time is measured from the command's start to its end (process start, Ray's start,
every run, the report); the speed-up is the 1-worker time over the 2-worker time. Ray's
per-run overhead is (Ray sweep - local sweep) / runs at the same worker count, beside the round
trip of an empty Ray task (submit to result, median of 200). The four ``ablation.csv`` must be
identical (same spec and seeds, any executor or worker count). Goal: speed-up >= 1.6 on 2 cores.

Usage (from the repository root, on an otherwise idle machine)::

    .venv/bin/python benchmarks/ablation_scaling.py --out benchmarks/results/ablation
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MANIPIPE = str(Path(sys.executable).with_name("manipipe"))

SPEC = """\
name: ablation_scaling
seed: 11
simulator: {plugin: mujoco}
perception: {plugin: proximity}
representation: {plugin: phase_tuple}
policy:
  plugin: q_learning
  params: {alpha: 0.5, gamma: 0.9, epsilon: {start: 0.5, end: 0.02, steps: 10}, explore_valid_only: true}
release: {plugin: bin}
planner: {plugin: ik}
task:
  plugin: conveyor_pick_place
  params: {shapes: [cuboid], speeds: [medium], alignments: [center], reward: paper}
train: {demonstrations: 0, autonomous: 4, demonstrator: random, change_target_every: 3, threshold_start: 1.0,
        threshold_end: 1.0, threshold_step: 0.0}
evaluate: {scenarios: 2, max_steps: 2, milestones: [2], figures: 0, baselines: [random]}
ablate:
  axes:
    - {path: policy.plugin, values: [q_learning, sarsa]}
    - {path: policy.params.alpha, values: [0.1, 0.3, 0.5, 0.9]}
  seeds: [1]
"""


def sweep(spec: Path, out: Path, executor: str, workers: int) -> dict[str, object]:
    """One ``manipipe ablate`` sweep; its wall time, runs' own times and table."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    started = time.perf_counter()
    done = subprocess.run([MANIPIPE, "ablate", str(spec), "--executor", executor, "--workers", str(workers),
                           "--out", str(out)], capture_output=True, text=True, env=env, check=False)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"{executor} x {workers} failed: {done.stderr[-2000:]}")
    directory = Path(done.stdout.splitlines()[0].removeprefix("ablation directory: "))
    state = json.loads((directory / "ablation.json").read_text())
    runs = [float(run["wall_time_s"]) for run in state["runs"]]
    return {"executor": executor, "workers": workers, "wall_s": round(wall, 2), "runs": len(runs),
            "run_s_mean": round(statistics.fmean(runs), 2), "table": (directory / "ablation.csv").read_text()}


def _empty() -> None:
    """The task whose round trip is timed."""


def ray_round_trip_ms(samples: int = 200) -> float:
    """Median ms from submitting an empty Ray task to having its result (a warm local Ray, 2 CPUs)."""
    import ray

    os.environ.setdefault("RAY_worker_niceness", "0")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        empty = ray.remote(num_cpus=1)(_empty)
        ray.get([empty.remote() for _ in range(4)])  # start the workers
        times = []
        for _ in range(samples):
            started = time.perf_counter()
            ray.get(empty.remote())
            times.append((time.perf_counter() - started) * 1000.0)
        return round(statistics.median(times), 2)
    finally:
        ray.shutdown()


def main() -> int:
    """Run the four sweeps and write ``OUT/ablation_scaling.json`` and ``.md``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "ablation")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as scratch:
        spec = Path(scratch) / "sweep.yaml"
        spec.write_text(SPEC)
        results = []
        for executor in ("local", "ray"):
            for workers in (1, 2):
                result = sweep(spec, Path(scratch) / f"{executor}{workers}", executor, workers)
                print(f"{executor} x {workers}: {result['wall_s']} s ({result['runs']} runs, "
                      f"{result['run_s_mean']} s each)", flush=True)
                results.append(result)
    tables = {str(r["table"]) for r in results}
    by = {(r["executor"], r["workers"]): r for r in results}
    speedup = {e: round(float(by[(e, 1)]["wall_s"]) / float(by[(e, 2)]["wall_s"]), 2) for e in ("local", "ray")}
    runs = int(by[("local", 1)]["runs"])
    overhead = {w: round((float(by[("ray", w)]["wall_s"]) - float(by[("local", w)]["wall_s"])) / runs * 1000.0, 0)
                for w in (1, 2)}
    round_trip = ray_round_trip_ms()
    summary = {"cores": os.cpu_count(), "python": platform.python_version(), "runs": runs,
               "sweeps": [{k: v for k, v in r.items() if k != "table"} for r in results],
               "speedup_2_workers": speedup, "ray_overhead_ms_per_run": overhead,
               "ray_empty_task_round_trip_ms": round_trip, "tables_identical": len(tables) == 1,
               "goal_speedup": 1.6}
    (args.out / "ablation_scaling.json").write_text(json.dumps(summary, indent=2) + "\n")
    lines = ["# Ablation sweeps: workers and executors", "",
             f"{runs} short cells (one seed each) on {os.cpu_count()} cores, timed from the command's start to its "
             "end. Generated by `benchmarks/ablation_scaling.py`.", "",
             "| executor | workers | sweep s | mean s per run (inside the worker) |", "| --- | --- | --- | --- |"]
    lines += [f"| {r['executor']} | {r['workers']} | {r['wall_s']} | {r['run_s_mean']} |" for r in results]
    lines += ["", f"- Speed-up on 2 workers: local **{speedup['local']}x**, Ray **{speedup['ray']}x** (goal >= 1.6x).",
              f"- Ray's overhead per run: {overhead[1]:.0f} ms on 1 worker, {overhead[2]:.0f} ms on 2 (the Ray sweep's "
              "time less the local one's, over the runs: Ray's start and shutdown included); an empty Ray task's "
              f"round trip: {round_trip} ms (median of 200).",
              f"- The four `ablation.csv` are {'identical' if len(tables) == 1 else 'NOT identical'}.", ""]
    (args.out / "ablation_scaling.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
