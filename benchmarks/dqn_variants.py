"""The DLO paper's DQN at the paper's budget: variants x seeds, both evaluation protocols, one table.

Usage (from the repository root)::

    .venv/bin/python benchmarks/dqn_variants.py --out benchmarks/results/dqn_mujoco            # every variant, 3 seeds
    .venv/bin/python benchmarks/dqn_variants.py --variants paper release --seeds 7 --workers 1 --out /tmp/dqn
    .venv/bin/python benchmarks/dqn_variants.py --simulator pybullet --out benchmarks/results/dqn_pybullet
    .venv/bin/python benchmarks/dqn_variants.py --quick --out /tmp/dqn_smoke                    # minutes

Every job is an ordinary ``manipipe run examples/dlo_reshape_dqn.yaml -o seed=S <variant's -o>``
with ``--demonstrations DIR``: the demonstration phase (200 transitions of the simulator-planning
oracle, the slow part) is recorded once per seed and simulator by a recording job, then replayed
into every variant of that seed (the learner receives the same calls as if the oracle had acted).
Every variant is evaluated on both protocols, ``paper`` (the training targets as trained on, new
initial shapes) and ``held_out`` (new target poses). The first variant also evaluates
``random_free_point`` on the same scenarios.

Results: ``OUT/jobs.jsonl`` (one line per finished job: its run directory, summary numbers and wall
times; a killed study continues from it), ``OUT/tables.json`` and ``OUT/tables.md`` (mean and
min-max over seeds per variant, protocol and milestone; repeated greedy actions; terminal
transitions of the recorded demonstrations; cost per job). Run directories land in ``OUT/runs/``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "examples" / "dlo_reshape_dqn.yaml"
MANIPIPE = str(Path(sys.executable).with_name("manipipe"))
RELEASE = "policy.params.input_features=[release_drow,release_dcol,release_distance]"

UNTRAINED = "train=null"
"""A variant with this override trains nothing: it replays no demonstrations, and none are recorded for it."""

VARIANTS: dict[str, tuple[str, list[str]]] = {
    "paper": ("the paper's method and protocol (no terminal at the threshold, the rope kept across targets)", []),
    "terminal_threshold": ("suspect 1 as before: reaching the threshold is a terminal transition",
                           ["train.terminal_at_threshold=true"]),
    "avoid_repeats": ("suspect 3: no action repeated in an unchanged state", ["policy.params.avoid_repeats=true"]),
    "wide": ("suspect 4, generic: dilated convolutions [1,2,4,8,1] + CoordConv + avoid_repeats",
             ["policy.params.dilations=[1,2,4,8,1]", "policy.params.coord_channels=true",
              "policy.params.avoid_repeats=true"]),
    "release": ("suspect 4, release-aware: the release offset planes as input + avoid_repeats",
                [RELEASE, "policy.params.avoid_repeats=true"]),
    "release_plans": ("release-aware input + avoid_repeats + the oracle's simulated alternatives in the replay "
                      "(learn_from_plans: real outcomes of ~12 cells per demonstrated state, beyond the paper)",
                      [RELEASE, "policy.params.avoid_repeats=true", "train.learn_from_plans=true"]),
    "plans": ("avoid_repeats + the oracle's simulated alternatives in the replay (learn_from_plans)",
              ["policy.params.avoid_repeats=true", "train.learn_from_plans=true"]),
    "myopic_plans": ("the one-step reward only (gamma 0) learned from the oracle's simulated alternatives "
                     "(learn_from_plans): can the network learn what the greedy ceiling knows?",
                     ["policy.params.gamma=0.0", "train.learn_from_plans=true"]),
    "budget_curve": ("the paper's method, also evaluated on the `paper` protocol after 200 (the end of the "
                     "demonstrations) and 350 transitions (train.evaluate_at): success against the training budget",
                     ["train.evaluate_at=[200,350]"]),
    "mirror": ("the limit (learning the grid-to-cell function from few states): every transition also stored "
               "mirrored three ways (augment: mirror, the scene's symmetry: 4x the replay)",
               ["policy.params.augment=mirror"]),
    "reset_scene": ("suspect 2 alone: a target change resets the rope to a new random one (keep_scene: false; its "
                    "own demonstrations, recorded again)", ["train.keep_scene=false"]),
    "drag": ("a model-based prior as input, beyond the paper's state: the drag_gain plane (the overlap gain a "
             "follow-the-leader drag model of the perceived path predicts for each rope cell; grid_path features: "
             "drag_outcome; its own demonstrations, recorded with it)",
             ["representation.params.features=[release_offset,drag_outcome]",
              "policy.params.input_features=[drag_gain]"]),
    "drag_skip": ("the drag_gain prior with a learned skip path to the Q-values (feature_skip: 10, one reward unit "
                  "k per unit of gain): the DQN learns a correction to the drag model's prediction (the drag "
                  "variant's demonstrations)",
                  ["representation.params.features=[release_offset,drag_outcome]",
                   "policy.params.input_features=[drag_gain]", "policy.params.feature_skip=10.0"]),
    "drag_greedy": ("no learning, the prior the drag variants are handed: each step grasps the cell of the largest "
                    "drag-model gain, the drag_gain plane's model (policy oracle, model: drag, bends: [0, 2, 4], no "
                    "plateau branches, no shape term; train: null)",
                    ["policy.plugin=oracle", "policy.params={model: drag, bends: [0.0, 2.0, 4.0], "
                     "plateau_branches: 0, shape_weight: 0.0}", UNTRAINED]),
    "drag_greedy_ftl": ("the same with plain follow-the-leader (bends: [0], the oracle's default drag model)",
                        ["policy.plugin=oracle", "policy.params={model: drag, plateau_branches: 0, shape_weight: 0.0}",
                         UNTRAINED]),
    "release_wide": ("release-aware input + dilated convolutions + CoordConv + avoid_repeats",
                     [RELEASE, "policy.params.dilations=[1,2,4,8,1]", "policy.params.coord_channels=true",
                      "policy.params.avoid_repeats=true"]),
}
"""Variant name -> (what it tests, its overrides of the example spec)."""

BASELINES = ["random_free_point"]
PROTOCOLS = ["paper", "held_out"]
MILESTONES = ("12", "18")
PAPER = {"12": 0.767, "18": 0.867}
QUICK_EVALUATE_AT = "train.evaluate_at=[4,8]"
"""``budget_curve``'s points in a ``--quick`` run (its budget is 12 transitions)."""
QUICK = ["task.params.scene.rope.segments=10", "task.params.scene.camera.width=128",
         "task.params.scene.camera.height=80", "train.demonstrations=6", "train.autonomous=6",
         "train.change_target_every=4", "policy.params.channels=8", "policy.params.batch_size=8",
         "policy.params.learn_starts=4", "evaluate.scenarios=2", "evaluate.max_steps=3", "evaluate.milestones=[2,3]"]


SCENES: dict[str, tuple[str, list[str]]] = {
    "default": ("the example's scene: camera 0.8 m over the table, 5 cm cells, the 0.5 m rope covers a median of "
                "10 cells (8-12) in the demonstrated states", []),
    "fine_grid": ("the camera at 0.55 m (3.4 cm cells, the same 0.5 m rope covers a median of 17 cells, 14-19), "
                  "initial shapes 2 cm inside the view",
                  ["task.params.scene.camera.distance=0.55", "task.params.scene.workspace_margin=0.02"]),
}
"""Scene name -> (what it is, its overrides of the example spec): suspect 5, the rope's scale on the grid."""


def _overrides(simulator: str, seed: int, quick: bool, scene: str = "default") -> list[str]:
    return [f"simulator.plugin={simulator}", f"seed={seed}", "evaluate.figures=0",
            f"evaluate.protocol=[{','.join(PROTOCOLS)}]", *SCENES[scene][1], *(QUICK if quick else [])]


def _command(overrides: Sequence[str], *, out: Path, demonstrations: Path, eval_workers: int = 1,
             resume: Sequence[str] = ()) -> list[str]:
    """The job's ``manipipe run``; with ``resume`` (``--resume RUN_DIR``) in its own directory instead of ``out``."""
    args = [MANIPIPE, "run", str(SPEC), *(resume or ["--out", str(out)]), "--demonstrations", str(demonstrations),
            "--workers", str(eval_workers)]
    for override in overrides:
        args += ["-o", override]
    return args


def _log_run_dir(log: Path) -> Path | None:
    """The run directory a manipipe command's output ``log`` names, or None."""
    if not log.is_file():
        return None
    for line in log.read_text(errors="replace").splitlines():
        if line.startswith("run directory: "):
            return Path(line.removeprefix("run directory: ").removesuffix(" (resumed)"))
    return None


def _alive(marker: Path) -> bool:
    """Whether ``marker`` (a job's ``.running`` file) names a study process that still runs (a stale one does not)."""
    try:
        pid = int(marker.read_text().strip() or "0")
    except (FileNotFoundError, ValueError):
        return marker.exists()  # an older study's marker without its pid: respected
    if pid <= 0:
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _resume_args(log: Path) -> list[str]:
    """``--resume RUN_DIR`` when ``log`` names a run that stopped midway (a checkpoint and no summary), else nothing.

    A stopped study (its parent killed, the machine's session over) continues each interrupted run
    from its last checkpoint, in training or in evaluation, instead of starting it again.
    """
    earlier = _log_run_dir(log)
    if earlier is not None and (earlier / "checkpoints" / "training.ckpt").is_file() \
            and not (earlier / "summary.json").exists():
        return ["--resume", str(earlier)]
    return []


def _run(args: list[str], log: Path) -> tuple[int, Path | None, float]:
    """Run one manipipe command, its output in ``log``; returns (exit code, run directory, wall seconds)."""
    started = time.perf_counter()
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    with log.open("w") as handle:
        code = subprocess.run(args, stdout=handle, stderr=subprocess.STDOUT, cwd=ROOT, env=env, check=False).returncode
    return code, _log_run_dir(log), time.perf_counter() - started


def repeated_actions(run_dir: Path, protocol: str, policy: str) -> dict[str, int]:
    """Greedy evaluation steps of ``policy`` that repeated the previous action, and those that left rho unchanged."""
    steps = repeats = unchanged = 0
    previous: dict[str, int] = {}
    for line in (run_dir / "metrics.jsonl").read_text().splitlines():
        row = json.loads(line)
        if row.get("type") != "transition" or row.get("phase") != "evaluate" or row.get("policy") != policy \
                or row.get("protocol", "held_out") != protocol:
            continue
        steps += 1
        repeats += previous.get(row["scenario"]) == row["action"]
        unchanged += abs(float(row.get("rho_after", 0.0)) - float(row.get("rho_before", 0.0))) < 1e-12
        previous[row["scenario"]] = row["action"]
    return {"steps": steps, "repeated": repeats, "unchanged": unchanged}


def job_record(variant: str, seed: int, run_dir: Path, wall: float, scene: str = "default") -> dict[str, Any]:
    """The numbers of one finished job, from its summary.json and metrics.jsonl."""
    summary = json.loads((run_dir / "summary.json").read_text())
    protocols = summary.get("evaluate_protocols") or {summary.get("evaluate_protocol", "held_out"):
                                                      summary["evaluate"]}
    results: dict[str, Any] = {}
    for protocol, policies in protocols.items():
        for policy, numbers in policies.items():
            results.setdefault(policy, {})[protocol] = {
                "success_within": numbers["success_within"], "mean_final_rho": numbers.get("mean_final_rho"),
                "failures": numbers["failures"], "repeats": repeated_actions(run_dir, protocol, policy)}
    wall = wall if np.isfinite(wall) else float(summary.get("wall_time_s", 0.0))  # an adopted run: its own time
    curve = [{"budget": int(row["points"][0]), "transitions": row["transitions"], "final": row["final"],
              "success_within": row["success_within"]} for row in summary.get("train", {}).get("budget_curve", [])]
    return {"variant": variant, "seed": seed, "scene": scene, "run_dir": str(run_dir), "wall_s": round(wall, 1),
            "train_wall_s": summary.get("train", {}).get("wall_time_s"),
            "evaluate_wall_s": summary.get("evaluate_wall_time_s"), "results": results,
            "curve": curve, "curve_protocol": summary.get("evaluate_protocol")}


def curve_lines(records: list[dict[str, Any]]) -> tuple[list[str], list[dict[str, Any]]]:
    """The success-against-budget table of the jobs that measured a curve (``budget_curve``), or nothing."""
    points: dict[tuple[str, int], dict[str, Any]] = {}
    for record in records:
        for row in record.get("curve") or []:
            point = points.setdefault((record["variant"], int(row["budget"])), {
                "seeds": [], "transitions": [], **{m: [] for m in MILESTONES},
                "protocol": record.get("curve_protocol")})
            point["seeds"].append(record["seed"])
            point["transitions"].append(int(row["transitions"]))
            for m in MILESTONES:
                point[m].append(float(row["success_within"].get(m, 0.0)))
    if not points:
        return [], []
    lines = ["## Success against the training budget (`train.evaluate_at`)", "",
             "The learner evaluated greedily after each budget on the main protocol's scenarios (the first of "
             "`evaluate.protocol`); the last point is the run's own evaluation. Each point runs at the first episode "
             "boundary at or after its budget.", "",
             "| variant | protocol | budget (transitions run) | seeds | within 12 steps | within 18 steps |",
             "| --- | --- | --- | --- | --- | --- |"]
    data = []
    for (variant, budget), point in sorted(points.items()):
        ran = f"{min(point['transitions'])}-{max(point['transitions'])}" if len(set(point["transitions"])) > 1 \
            else str(point["transitions"][0])
        lines.append(f"| `{variant}` | `{point['protocol']}` | {budget} ({ran}) | "
                     f"{', '.join(map(str, sorted(point['seeds'])))} | {_stats(point['12'])} | {_stats(point['18'])} |")
        data.append({"variant": variant, "budget": budget, **point})
    return [*lines, ""], data


def demonstration_terminals(directory: Path) -> list[dict[str, Any]]:
    """Per recorded log: acted transitions, how many reached the curriculum threshold, planned ones."""
    from manipipe.core.checkpoints import from_safe, read_checkpoint

    rows = []
    for path in sorted(directory.glob("demonstrations-*.ckpt")):
        episodes = from_safe(read_checkpoint(path)["episodes"])
        acted = [s["acted"] for e in episodes for s in e["steps"] if s["acted"] is not None]
        planned = [p for e in episodes for s in e["steps"] for p in s["planned"]]
        rows.append({"log": path.name, "episodes": len(episodes), "acted": len(acted),
                     "at_threshold": sum(bool(a["ending"][1]) for a in acted),
                     "planned": len(planned), "planned_at_threshold": sum(bool(p["ending"][1]) for p in planned)})
    return rows


def _stats(values: list[float]) -> str:
    if not values:
        return "-"
    return (f"{np.mean(values):.1%} [{min(values):.1%}, {max(values):.1%}]" if len(values) > 1
            else f"{values[0]:.1%} (1 seed)")


def aggregate(records: list[dict[str, Any]]) -> dict[tuple[str, str], dict[str, Any]]:
    """Per (policy, protocol): the seeds, success rates per milestone, final rhos and repeat counts of ``records``.

    The variant's own policy's rows (the DQN's, or another policy a variant runs instead) are named by the
    variant, a baseline's by its policy (measured once per seed).
    """
    rows: dict[tuple[str, str], dict[str, Any]] = {}
    for record in records:
        for policy, by_protocol in record["results"].items():
            name = policy if policy in BASELINES else record["variant"]
            for protocol, numbers in by_protocol.items():
                row = rows.setdefault((name, protocol), {"seeds": [], **{m: [] for m in MILESTONES}, "rho": [],
                                                         "repeated": 0, "unchanged": 0, "steps": 0})
                if record["seed"] in row["seeds"]:
                    continue
                row["seeds"].append(record["seed"])
                for m in MILESTONES:
                    row[m].append(float(numbers["success_within"].get(m, 0.0)))
                row["rho"].append(float(numbers["mean_final_rho"] or 0.0))
                for key in ("repeated", "unchanged", "steps"):
                    row[key] += int(numbers["repeats"][key])
    return rows


PARITY_POINTS = 10.0
"""The issue's engine-parity target: PyBullet's success rates within this many points of MuJoCo's."""


def parity_lines(rows: dict[tuple[str, str], dict[str, Any]], other: dict[tuple[str, str], dict[str, Any]], *,
                 simulator: str, other_simulator: str) -> tuple[list[str], list[dict[str, Any]]]:
    """The table comparing this engine's rows with ``other_simulator``'s, for the rows both measured."""
    lines = [f"## Engine parity: {simulator} against {other_simulator}", "",
             f"Mean success over each engine's seeds; the target is {simulator} within {PARITY_POINTS:.0f} points of "
             f"{other_simulator} (issue 14). Each cell names its training seeds.", "",
             f"| policy | protocol | within | {simulator} (seeds) | {other_simulator} (seeds) | difference (points) "
             f"| within {PARITY_POINTS:.0f} points |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    data = []
    for (name, protocol), row in rows.items():
        theirs = other.get((name, protocol))
        if theirs is None:
            continue
        for m in MILESTONES:
            ours_mean, theirs_mean = float(np.mean(row[m])), float(np.mean(theirs[m]))
            difference = 100.0 * (ours_mean - theirs_mean)
            ours_seeds, their_seeds = (", ".join(map(str, sorted(r["seeds"]))) for r in (row, theirs))
            lines.append(f"| `{name}` | `{protocol}` | {m} | {_stats(row[m])} ({ours_seeds}) | {_stats(theirs[m])} "
                         f"({their_seeds}) | {difference:+.1f} | {'yes' if abs(difference) <= PARITY_POINTS else 'no'} "
                         "|")
            data.append({"policy": name, "protocol": protocol, "within": int(m), simulator: row[m],
                         other_simulator: theirs[m], "difference_points": round(difference, 1),
                         "seeds": sorted(row["seeds"]), f"{other_simulator}_seeds": sorted(theirs["seeds"])})
    return ([*lines, ""] if data else []), data


def tables(records: list[dict[str, Any]], *, simulator: str, demonstrations: Path, scene: str = "default",
           compare_with: tuple[str, list[dict[str, Any]]] | None = None,
           known_demonstrations: Sequence[dict[str, Any]] = ()) -> tuple[str, dict[str, Any]]:
    """The Markdown and JSON tables of the finished jobs (and their parity with another engine's, if given).

    ``known_demonstrations``: rows of the demonstrations table measured before (the last
    ``tables.json``'s), kept for logs no longer in ``demonstrations`` (a study continued on another
    machine with only its new logs); a log on disk is counted again.
    """
    rows = aggregate(records)
    lines = [f"# The DQN at the paper's budget on {simulator}, scene `{scene}`", "",
             f"Scene `{scene}`: {SCENES[scene][0]}.", "",
             "Each cell: mean over training seeds [min, max]; paper (real robot, 30 scenarios): 76.7 % within 12 "
             "steps, 86.7 % within 18. Generated by `benchmarks/dqn_variants.py`.", ""]
    data: dict[str, Any] = {"simulator": simulator, "scene": scene, "rows": [], "jobs": []}
    for protocol in PROTOCOLS:
        lines += [f"## Protocol `{protocol}`", "",
                  "| policy | what it tests | seeds | within 12 steps | within 18 steps | mean final rho "
                  "| greedy steps repeating the last action | steps leaving rho unchanged |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for (name, row_protocol), row in rows.items():
            if row_protocol != protocol:
                continue
            what = VARIANTS[name][0] if name in VARIANTS else "baseline"
            steps = max(1, row["steps"])
            lines.append(f"| `{name}` | {what} | {', '.join(map(str, sorted(row['seeds'])))} | {_stats(row['12'])} | "
                         f"{_stats(row['18'])} | {np.mean(row['rho']):.3f} | {row['repeated']}/{row['steps']} "
                         f"({row['repeated'] / steps:.0%}) | {row['unchanged']}/{row['steps']} "
                         f"({row['unchanged'] / steps:.0%}) |")
            data["rows"].append({"policy": name, "protocol": protocol, "seeds": sorted(row["seeds"]),
                                 "within_12": row["12"], "within_18": row["18"], "final_rho": row["rho"],
                                 "repeated": row["repeated"], "unchanged": row["unchanged"], "steps": row["steps"]})
        lines.append("")
    curve, data["curve"] = curve_lines(records)
    lines += curve
    if compare_with is not None:
        parity, data["parity"] = parity_lines(rows, aggregate(compare_with[1]), simulator=simulator,
                                              other_simulator=compare_with[0])
        lines += parity
    terminals = demonstration_terminals(demonstrations) if demonstrations.is_dir() else []
    counted = {t["log"] for t in terminals}
    terminals = sorted([*terminals, *(t for t in known_demonstrations if t["log"] not in counted)],
                       key=lambda t: t["log"])
    if terminals:
        lines += ["## Recorded demonstrations (suspect 1: transitions that reached the curriculum threshold)", "",
                  "| log | episodes | acted | acted reaching the threshold | planned alternatives "
                  "| planned reaching it |",
                  "| --- | --- | --- | --- | --- | --- |"]
        lines += [f"| `{t['log']}` | {t['episodes']} | {t['acted']} | {t['at_threshold']} | {t['planned']} | "
                  f"{t['planned_at_threshold']} |" for t in terminals]
        lines.append("")
    lines += ["## Cost per job (this machine, 2 cores, jobs side by side: `--workers`)", "",
              "| variant | seed | train s | evaluate s (both protocols) | wall s |", "| --- | --- | --- | --- | --- |"]
    for record in records:
        lines.append(f"| `{record['variant']}` | {record['seed']} | {record['train_wall_s']} | "
                     f"{record['evaluate_wall_s']} | {record['wall_s']} |")
        data["jobs"].append({k: record[k] for k in ("variant", "seed", "run_dir", "train_wall_s", "evaluate_wall_s",
                                                    "wall_s")})
    data["demonstrations"] = terminals
    return "\n".join(lines) + "\n", data


def main(argv: Sequence[str] | None = None) -> int:
    """Run the study (or continue it from OUT/jobs.jsonl) and write its tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--simulator", default="mujoco", choices=["mujoco", "pybullet"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[7, 8, 9])
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--workers", type=int, default=2, help="jobs at once")
    parser.add_argument("--eval-workers", type=int, default=1, metavar="N",
                        help="each job evaluates its episodes in N processes (manipipe run --workers N; the same "
                        "numbers): on a machine with more cores than jobs")
    parser.add_argument("--demonstrations", type=Path, default=None,
                        help="where the demonstration logs are kept (default OUT/demonstrations)")
    parser.add_argument("--quick", action="store_true", help="a smoke run: tiny rope, camera and budgets")
    parser.add_argument("--scene", default="default", choices=list(SCENES),
                        help="the scene preset: " + "; ".join(f"{k}: {v[0]}" for k, v in SCENES.items()))
    parser.add_argument("--variant-major", action="store_true",
                        help="run every seed of a variant before the next variant (default: every variant of a seed)")
    parser.add_argument("--tables-only", action="store_true", help="rewrite the tables from OUT/jobs.jsonl")
    parser.add_argument("--adopt", nargs=3, action="append", default=[], metavar=("VARIANT", "SEED", "RUN_DIR"),
                        help="journal a finished run of VARIANT and SEED that this script started but did not record "
                        "(its parent was stopped); repeatable")
    parser.add_argument("--baseline-seeds", type=int, nargs="*", default=None,
                        help="the seeds whose first variant also evaluates the baselines (default: every seed)")
    parser.add_argument("--compare-with", nargs=2, default=None, metavar=("SIMULATOR", "JOURNAL"),
                        help="add the parity table against another engine's study (its jobs.jsonl), e.g. "
                        "--compare-with mujoco benchmarks/results/dqn_mujoco/jobs.jsonl")
    args = parser.parse_args(argv)
    out: Path = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    demonstrations = (args.demonstrations or out / "demonstrations").resolve()
    journal = out / "jobs.jsonl"
    def journaled() -> list[dict[str, Any]]:  # this scene's finished jobs (a journal may hold other scenes')
        lines = journal.read_text().splitlines() if journal.exists() else []
        return [r for r in map(json.loads, lines) if r.get("scene", "default") == args.scene]

    records = journaled()
    done = {(r["variant"], r["seed"]) for r in records}
    (out / "logs").mkdir(exist_ok=True)
    for variant, seed, run_dir in args.adopt:
        if (variant, int(seed)) not in done:
            adopted = job_record(variant, int(seed), Path(run_dir).resolve(), float("nan"), args.scene)
            with journal.open("a") as handle:
                handle.write(json.dumps(adopted) + "\n")
            records.append(adopted)
            done.add((variant, int(seed)))

    def variant_overrides(variant: str) -> list[str]:
        return [QUICK_EVALUATE_AT if args.quick and o.startswith("train.evaluate_at=") else o
                for o in VARIANTS[variant][1]]

    def recording(job: tuple[str, int]) -> tuple[Path, list[str]]:
        """The demonstration log a job replays (its variant's overrides decide it) and the overrides recording it."""
        from manipipe.core.demonstrations import demonstration_path
        from manipipe.core.spec import load_spec

        variant, seed = job
        overrides = [*_overrides(args.simulator, seed, args.quick, args.scene), *variant_overrides(variant),
                     "train.autonomous=0", "evaluate.scenarios=1", "evaluate.max_steps=1", "evaluate.milestones=[1]",
                     "evaluate.baselines=[]",
                     "evaluate.protocol=[held_out]"]
        resolved = load_spec(SPEC, overrides=overrides).spec.model_dump(mode="json")
        return demonstration_path(demonstrations, resolved), overrides

    def record_demonstrations(path: Path, overrides: list[str]) -> None:
        if path.exists():
            return
        seed = next(o.split("=", 1)[1] for o in overrides if o.startswith("seed="))
        log = out / "logs" / f"record-{seed}-{path.stem.rsplit('-', 1)[-1]}.log"
        # a recording stopped midway continues: its checkpoint carries the log so far
        command = _command(overrides, out=out / "runs" / "_record", demonstrations=demonstrations,
                           resume=_resume_args(log))
        code, _, wall = _run(command, log)
        print(f"demonstrations of seed {seed} ({path.name}): exit {code}, {wall:.0f} s", flush=True)

    def variant_job(variant: str, seed: int) -> dict[str, Any] | None:
        # Another study on the same OUT may have done it or be running it: skip it then.
        running = out / "logs" / f"{variant}-{seed}.running"
        if any((r["variant"], r["seed"]) == (variant, seed) for r in journaled()) or _alive(running):
            return None
        running.write_text(str(os.getpid()))
        try:
            return _variant_job(variant, seed)
        finally:
            running.unlink(missing_ok=True)

    def _variant_job(variant: str, seed: int) -> dict[str, Any] | None:
        baselines = variant == args.variants[0] and (args.baseline_seeds is None or seed in args.baseline_seeds)
        overrides = [*_overrides(args.simulator, seed, args.quick, args.scene), *variant_overrides(variant),
                     f"evaluate.baselines=[{','.join(BASELINES) if baselines else ''}]"]
        log = out / "logs" / f"{variant}-{seed}.log"
        code, run_dir, wall = _run(_command(overrides, out=out / "runs" / variant, demonstrations=demonstrations,
                                            eval_workers=args.eval_workers, resume=_resume_args(log)), log)
        if code != 0 or run_dir is None:
            print(f"{variant} seed {seed}: failed (exit {code}), see {out / 'logs' / f'{variant}-{seed}.log'}",
                  flush=True)
            return None
        result = job_record(variant, seed, run_dir if run_dir.is_absolute() else ROOT / run_dir, wall, args.scene)
        with journal.open("a") as handle:
            handle.write(json.dumps(result) + "\n")
        dqn = next((r for policy, r in result["results"].items() if policy not in BASELINES), {})
        rates = [f"{p} " + "/".join(f"{dqn[p]['success_within'].get(m, 0):.0%}" for m in MILESTONES) for p in dqn]
        print(f"{variant} seed {seed}: " + "; ".join(rates) + f" ({wall:.0f} s)", flush=True)
        return result

    if not args.tables_only:
        order = [(v, s) for v in args.variants for s in args.seeds] if args.variant_major else \
            [(v, s) for s in args.seeds for v in args.variants]
        todo = [job for job in order if job not in done]
        todo_trained = [job for job in todo if UNTRAINED not in VARIANTS[job[0]][1]]
        # one recording per demonstration log the pending jobs replay and that is missing (a variant that changes
        # what the demonstrations are, such as train.keep_scene, has its own)
        recordings = {path: overrides for path, overrides in map(recording, todo_trained)}
        with ThreadPoolExecutor(max_workers=args.workers) as pool:
            list(pool.map(lambda item: record_demonstrations(*item), recordings.items()))
            for result in pool.map(lambda job: variant_job(*job), todo):
                if result is not None:
                    records.append(result)
    compare_with = None
    if args.compare_with is not None:
        other_simulator, other_journal = args.compare_with
        other = [r for r in map(json.loads, Path(other_journal).read_text().splitlines())
                 if r.get("scene", "default") == args.scene]
        compare_with = (other_simulator, other)
    previous = out / "tables.json"
    known = json.loads(previous.read_text()).get("demonstrations", []) if previous.is_file() else []
    markdown, data = tables(records, simulator=args.simulator, demonstrations=demonstrations, scene=args.scene,
                            compare_with=compare_with, known_demonstrations=known)
    (out / "tables.md").write_text(markdown)
    (out / "tables.json").write_text(json.dumps(data, indent=2) + "\n")
    print(f"tables: {out / 'tables.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
