"""``manipipe reproduce dlo``: the DLO reshaping paper's evaluation with one command.

An ablation (:mod:`manipipe.core.ablation`) of ``reproduce_dlo.yaml`` (shipped beside this module)
over the policies x 3 seeds: the TorchRL DQN and tabular Q-learning, each trained with the paper's
protocol (200 demonstrated and 300 autonomous transitions), and the baselines random,
random_free_point, path_order and the oracle, each a cell of its own with no training (``train:
null`` in their cells: an axis over ``train`` with the learners' section and ``null``, the mismatched
pairs excluded). Every cell of a seed is evaluated on the same scenarios (``evaluate.seed``), on both
protocols (the paper's 30 targets from new initial shapes, and held-out poses). The demonstrations
are recorded once per seed and replayed into the other learner (``OUT/demonstrations``). Beside the
ablation's own report it writes ``reproduction.md`` (also, marked partial, when interrupted):

- the success table (mean [min, max] over seeds within 12 and 18 steps, per protocol and policy)
  beside the paper's 76.7 % / 86.7 %;
- Fig. 4: the DQN's Q-value maps over its evaluation episodes (the runs' montages);
- Fig. 7-8: the binarized image sequences of its evaluation episodes;
- the DQN's success against its training budget (after 200, 350 and 500 requested transitions, mean
  and min-max over seeds, the actual counts beside) beside the paper's point at 500.

A full run first times the full-size scene here (a few seconds) and prints its estimated duration
from that and the reference costs (:data:`MINUTES_PER_RUN`). ``--quick`` shrinks every budget
(10-segment rope, 128x80 camera, 4 targets, 6 + 6 transitions, 2 scenarios of 3 steps): a smoke run of a few
minutes, used in a test; its numbers mean nothing.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from .paper import PAPER_DQN, PAPER_RESULTS, PAPER_TRANSITIONS

SPEC_NAME = "reproduce_dlo.yaml"
DQN_AXIS = "ablate.axes.0.values.0.params"
TRAIN_AXIS = "ablate.axes.1.values.0"
"""The learners' train section in the spec (the baselines' cells have none)."""
QUICK = ["task.params.scene.rope.segments=10", "task.params.scene.camera.width=128",
         "task.params.scene.camera.height=80", "task.params.library_size=4", f"{TRAIN_AXIS}.targets=4",
         f"{TRAIN_AXIS}.demonstrations=6", f"{TRAIN_AXIS}.autonomous=6",
         f"{TRAIN_AXIS}.change_target_every=4", f"{TRAIN_AXIS}.evaluate_at=[4,8]", f"{TRAIN_AXIS}.checkpoint_every=4",
         f"{DQN_AXIS}.channels=8", f"{DQN_AXIS}.batch_size=8", f"{DQN_AXIS}.learn_starts=4",
         "evaluate.scenarios=2", "evaluate.max_steps=3", "evaluate.milestones=[2,3]", "evaluate.figures=1"]
"""The ``--quick`` overrides: every budget a smoke run's."""
MINUTES_PER_RUN = {"dqn": 30.0, "q_learning": 25.0, "oracle": 70.0, "random": 8.0, "random_free_point": 8.0,
                   "path_order": 8.0}
"""Wall minutes of one full run of each cell on one core of the 2-core development machine (MuJoCo), from
measured parts: the DQN's paper-budget run 27 min (24 training, most of it the oracle demonstrator's
lookahead) plus its second protocol; Q-learning replays the recorded demonstrations; the oracle ~70 s per
scenario on 2 x 30 scenarios; the other baselines 2 x 30 episodes of at most 18 steps (~0.5 s a step)."""
REFERENCE_CALIBRATION_S = 3.5
"""What :func:`calibrate` measured on that machine (the reference :data:`MINUTES_PER_RUN` is scaled by)."""


def spec_path() -> Path:
    """The shipped spec of the reproduction."""
    return Path(str(resources.files(__package__) / SPEC_NAME))


def configure(parser: argparse.ArgumentParser) -> None:
    """The arguments of ``manipipe reproduce dlo``."""
    parser.add_argument("--simulator", choices=("mujoco", "pybullet"), default="mujoco")
    parser.add_argument("--quick", action="store_true", help="every budget a smoke run's (minutes; numbers mean "
                        "nothing)")
    parser.add_argument("--out", type=Path, default=None, help="parent folder of the ablation directory "
                        "(default: runs)")
    parser.add_argument("--workers", type=int, default=None, metavar="N", help="runs at once (default: the cores)")
    parser.add_argument("--executor", choices=("local", "ray"), default="local")
    parser.add_argument("--address", default=None, metavar="ADDR", help="with --executor ray: the cluster to join")
    parser.add_argument("--resume", type=Path, default=None, metavar="ABLATION_DIR",
                        help="continue a reproduction (same --simulator and --quick)")


def _overrides(args: argparse.Namespace) -> list[str]:
    return [f"simulator.plugin={args.simulator}", *(QUICK if args.quick else [])]


def calibrate(simulator: str) -> float:
    """Wall seconds, here, of building the full-size scene and two random-grasp episodes of two steps in it.

    The reproduction's reference costs (:data:`MINUTES_PER_RUN`) are scaled by this over
    :data:`REFERENCE_CALIBRATION_S` (the same measurement on the machine they were measured on).
    """
    import time

    from manipipe.core.pipeline import Pipeline
    from manipipe.core.protocols import evaluate, evaluation_scenarios
    from manipipe.core.spec import load_spec

    resolved = load_spec(spec_path(), overrides=[
        f"simulator.plugin={simulator}", "ablate=null", 'policy={"plugin": "random"}', "task.params.library_size=1",
        "evaluate.scenarios=2", "evaluate.max_steps=2", "evaluate.milestones=[2]", "evaluate.figures=0",
        "evaluate.protocol=[paper]"])
    settings = resolved.spec.evaluate
    assert settings is not None
    started = time.perf_counter()
    pipeline = Pipeline(resolved)
    try:
        scenarios = evaluation_scenarios(pipeline, settings, "paper")
        evaluate(pipeline, settings, policies={"random": pipeline.policy}, scenarios=scenarios)
    finally:
        pipeline.close()
    return time.perf_counter() - started


def estimate_minutes(runs: Sequence[str], workers: int, scale: float) -> float:
    """Wall minutes of ``runs`` (each its policy) on ``workers``: the reference costs times ``scale``.

    The longest run is a floor (one run is not split between workers).
    """
    costs = [MINUTES_PER_RUN.get(policy, max(MINUTES_PER_RUN.values())) * scale for policy in runs]
    return max(sum(costs) / max(1, min(workers, len(costs))), max(costs)) if costs else 0.0


def _runs_to_do(plan: Any, resume: Path | None) -> list[str]:
    """The policy of every run not finished yet (all of them, unless ``resume``'s state says some are)."""
    done: set[tuple[int, int]] = set()
    state = None if resume is None else resume / "ablation.json"
    if state is not None and state.is_file():
        try:
            rows = json.loads(state.read_text(encoding="utf-8")).get("runs", [])
            done = {(int(r["cell"]), int(r["seed"])) for r in rows if r.get("status") == "ok"}
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            done = set()  # run_ablation reports an unreadable state as bad input
    return [cell.labels["policy"] for cell in plan.cells for seed in plan.seeds if (cell.index, seed) not in done]


def _ablation_directories(out: Path, name: str) -> set[Path]:
    return set(out.glob(f"{name}-ablation-*")) if out.is_dir() else set()


def run(args: argparse.Namespace) -> int:
    """Run the reproduction; its exit code (1 when a run failed, 130 when interrupted: the partial report written)."""
    import os

    from manipipe.core.ablation import plan_ablation, run_ablation
    from manipipe.core.errors import InputError

    if args.resume is not None and args.out is not None:
        raise InputError("--out and --resume: a resumed reproduction stays in its own directory; give one of them")
    plan = plan_ablation(spec_path(), overrides=_overrides(args))
    workers = args.workers or os.cpu_count() or 1
    policies = [cell.labels["policy"] for cell in plan.cells]
    if not args.quick:
        print(f"reproduce dlo on {args.simulator}: timing the full-size scene here to estimate the run ...",
              file=sys.stderr, flush=True)
        measured = calibrate(args.simulator)
        scale = measured / REFERENCE_CALIBRATION_S
        todo = _runs_to_do(plan, args.resume)
        minutes = estimate_minutes(todo, workers, scale)
        plural = "s" if workers != 1 else ""
        print(f"reproduce dlo on {args.simulator}: {len(plan.cells)} policies ({', '.join(policies)}) x "
              f"{len(plan.seeds)} seeds = {len(plan.cells) * len(plan.seeds)} runs, {len(todo)} to run on {workers} "
              f"worker{plural}: estimated {math.ceil(minutes / 60 * 10) / 10} h on this machine (an estimate: each "
              "policy's measured minutes per run on the 2-core development machine, "
              + ", ".join(f"{p} {MINUTES_PER_RUN.get(p, 0):g}" for p in policies)
              + f", times {scale:.2f}, this machine's time for a short scene test, {measured:.1f} s, over that "
              f"machine's {REFERENCE_CALIBRATION_S:g} s)", file=sys.stderr, flush=True)
    out = args.out or Path("runs")
    again = ["manipipe", "reproduce", "dlo", "--simulator", args.simulator, *(["--quick"] if args.quick else []),
             *(["--workers", str(args.workers)] if args.workers is not None else []),
             *(["--executor", args.executor] if args.executor != "local" else []),
             *(["--address", args.address] if args.address is not None else [])]
    resume_command = " ".join(shlex.quote(w) for w in again) + " --resume {directory}"
    before = _ablation_directories(out, plan.base.spec.name) if args.resume is None else set()
    # beside the ablation directory (a resumed one finds the recordings its first attempt made)
    demonstrations = (args.resume.parent if args.resume is not None else out) / "demonstrations"
    try:
        result = run_ablation(plan, out=out, workers=args.workers, executor=args.executor, address=args.address,
                              resume=args.resume, demonstrations=demonstrations,
                              resume_command=resume_command)
    except SystemExit as stop:
        if stop.code == 130:  # interrupted: the report of the finished runs, as the ablation's own
            made = sorted(_ablation_directories(out, plan.base.spec.name) - before)
            directory = args.resume if args.resume is not None else (made[-1] if made else None)
            if directory is not None and (directory / "ablation.json").is_file():
                rows = json.loads((directory / "ablation.json").read_text(encoding="utf-8")).get("runs", [])
                path = write_reproduction(directory, rows, plan.seeds,
                                          partial=resume_command.format(directory=shlex.quote(str(directory))))
                print(f"reproduction: {path} (partial: the finished runs)", flush=True)
        raise
    path = write_reproduction(result.directory, result.rows, plan.seeds)
    print(f"reproduction: {path}")
    return result.code


def _stats(values: Sequence[float]) -> str:
    from manipipe.core.ablation_report import mean_min_max

    stats = mean_min_max(values)
    return "-" if stats is None else f"{stats[0]:.1%} [{stats[1]:.1%}, {stats[2]:.1%}]"


def _summaries(directory: Path, rows: Sequence[Mapping[str, Any]]) -> list[tuple[Mapping[str, Any], dict[str, Any]]]:
    found = []
    for row in rows:
        path = directory / str(row["run_dir"]) / "summary.json"
        if row.get("status") == "ok" and path.is_file():
            summary = json.loads(path.read_text(encoding="utf-8"))
            spec = directory / str(row["run_dir"]) / "spec.yaml"
            if spec.is_file():  # the requested training budget: the budget curve's last point
                import yaml

                train = (yaml.safe_load(spec.read_text(encoding="utf-8")) or {}).get("train") or {}
                summary["_requested_transitions"] = int(train.get("demonstrations", 0)) + int(
                    train.get("autonomous", 0))
            found.append((row, summary))
    return found


def success_table(runs: Sequence[tuple[Mapping[str, Any], dict[str, Any]]]) -> list[str]:
    """Markdown: per protocol and policy (each a cell of its own), success within each milestone over the seeds."""
    protocols: dict[str, dict[str, dict[str, list[float]]]] = {}
    milestones: list[str] = []
    for row, summary in runs:
        policy = str(row["labels"]["policy"])
        by_protocol = summary.get("evaluate_protocols") or {summary["evaluate_protocol"]: summary["evaluate"]}
        for protocol, policies in by_protocol.items():
            table = protocols.setdefault(protocol, {})
            result = policies.get(policy)
            if result is None:
                continue
            for milestone, rate in result["success_within"].items():
                table.setdefault(policy, {}).setdefault(milestone, []).append(float(rate))
                if milestone not in milestones:
                    milestones.append(milestone)
    lines = []
    for protocol, table in protocols.items():
        lines += [f"### Protocol `{protocol}`", "",
                  "| policy | seeds | " + " | ".join(f"within {m}" for m in milestones) + " |",
                  "|" + " --- |" * (2 + len(milestones))]
        for name, rates in table.items():
            seeds = max(len(v) for v in rates.values())
            lines.append(f"| `{name}` | {seeds} | " + " | ".join(_stats(rates.get(m, [])) for m in milestones) + " |")
        paper = [f"{PAPER_RESULTS[int(m)]:.1%}" if int(m) in PAPER_RESULTS else "-" for m in milestones]
        lines += [f"| {PAPER_DQN.label} | - | " + " | ".join(paper) + " |", ""]
    return lines


def budget_points(runs: Sequence[tuple[Mapping[str, Any], dict[str, Any]]]) -> dict[int, dict[str, Any]]:
    """The DQN's budget curve over the seeds, by requested point: the actual transition counts and the rates.

    The requested points are each ``train.evaluate_at`` value, then the requested budget (demonstrations +
    autonomous) for the final evaluation; seeds whose episodes ended at other counts share a point.
    """
    points: dict[int, dict[str, Any]] = {}
    for row, summary in runs:
        if row["labels"]["policy"] != "dqn":
            continue
        for entry in summary.get("train", {}).get("budget_curve") or []:
            requested = [int(summary.get("_requested_transitions") or entry["transitions"])] if entry.get("final") \
                else [int(p) for p in entry.get("points") or [entry["transitions"]]]
            for point in requested:
                slot = points.setdefault(point, {"transitions": [], "seeds": [], "success_within": {}})
                slot["transitions"].append(int(entry["transitions"]))
                slot["seeds"].append(row["seed"])
                for milestone, rate in entry["success_within"].items():
                    slot["success_within"].setdefault(str(milestone), []).append(100.0 * float(rate))
    return dict(sorted(points.items()))


def budget_figure(runs: Sequence[tuple[Mapping[str, Any], dict[str, Any]]], path: Path) -> Path | None:
    """The DQN's success against its requested training budget over the seeds (mean, min-max band), the paper's."""
    points = budget_points(runs)
    if not points:
        return None
    from manipipe.core.figures import pyplot, save_figure

    plt = pyplot()
    fig, axis = plt.subplots(figsize=(5.5, 3.6))
    milestones = list(next(iter(points.values()))["success_within"])
    xs = list(points)
    for milestone in milestones:
        values = [points[x]["success_within"].get(milestone, []) for x in xs]
        shown = [(x, v) for x, v in zip(xs, values, strict=True) if v]
        line = axis.plot([x for x, _ in shown], [sum(v) / len(v) for _, v in shown], marker="o",
                         label=f"DQN, within {milestone}")[0]
        axis.fill_between([x for x, _ in shown], [min(v) for _, v in shown], [max(v) for _, v in shown],
                          color=line.get_color(), alpha=0.15)
        if int(milestone) in PAPER_RESULTS:
            axis.plot([PAPER_TRANSITIONS], [100.0 * PAPER_RESULTS[int(milestone)]], marker="*", markersize=12,
                      color=line.get_color(), linestyle="none", label=f"paper, within {milestone}")
    axis.set_xlabel("training transitions (requested)")
    axis.set_ylabel("solved (%)")
    axis.set_ylim(0, 100)
    axis.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def budget_table(runs: Sequence[tuple[Mapping[str, Any], dict[str, Any]]]) -> list[str]:
    """Markdown: per requested point, the seeds, the actual transition counts and each milestone's success."""
    points = budget_points(runs)
    if not points:
        return []
    milestones = list(next(iter(points.values()))["success_within"])
    lines = ["| requested transitions | seeds | actual transitions | "
             + " | ".join(f"within {m}" for m in milestones) + " |", "|" + " --- |" * (3 + len(milestones))]
    for point, slot in points.items():
        low, high = min(slot["transitions"]), max(slot["transitions"])
        actual = str(low) if low == high else f"{low}-{high}"
        lines.append(f"| {point} | {len(slot['seeds'])} | {actual} | " + " | ".join(
            _stats([v / 100.0 for v in slot["success_within"].get(m, [])]) for m in milestones) + " |")
    return [*lines, "", "A point is evaluated at the first episode boundary at or after it, so the actual counts "
            "can differ between seeds; the seeds are grouped by the point requested (`train.evaluate_at`, then "
            "the whole budget).", ""]


def write_reproduction(directory: Path, rows: Sequence[Mapping[str, Any]], seeds: Sequence[int], *,
                       partial: str | None = None) -> Path:
    """Write ``reproduction.md`` (and its budget figure) in the ablation directory; returns its path.

    Args:
        directory: the ablation directory.
        rows: every run's record (``ablation.json``'s ``runs``), finished or not.
        seeds: the ablation's seeds.
        partial: the command that continues an interrupted reproduction (the report says it is partial).
    """
    runs = _summaries(directory, rows)
    lines = ["# The DLO reshaping paper, reproduced", ""]
    if partial is not None:
        lines += [f"**Partial**: the reproduction was interrupted with {len(runs)} of {len(rows)} runs finished; "
                  f"this report is of those. Continue with: `{partial}`", ""]
    lines += [f"An ablation over the policies x seeds {', '.join(map(str, seeds))} "
              f"([report.md](report.md): every metric; `runs/`: every run): the learners trained with the paper's "
              "protocol, the baselines untrained, each policy a cell of its own, evaluated on the same scenarios "
              f"per seed. {len(runs)} of {len(rows)} runs finished. Success: rho > 0.9 on the simulator's rope "
              "within the step budget; mean [min, max] over the seeds.", "",
              "## Success (the paper's Sec. VI beside ours)", "", *success_table(runs)]
    figure = budget_figure(runs, directory / "figures" / "dqn_budget_curve.png")
    if figure is not None:
        lines += ["## The DQN against its training budget", "", "![budget](figures/dqn_budget_curve.png)", "",
                  *budget_table(runs)]
    dqn = [(row, summary) for row, summary in runs if row["labels"]["policy"] == "dqn"]
    if dqn:
        row, summary = dqn[0]
        montages = [f for f in summary.get("figures", []) if f.endswith("_dqn.png")]
        sequences = [f for f in summary.get("figures", []) if f.endswith("_dqn_sequence.png")]
        base = str(row["run_dir"])
        if montages:
            lines += [f"## Fig. 4: the DQN's Q-value maps (seed {row['seed']})", "",
                      *[f"![Q-values]({base}/{f})" for f in montages[:3]], ""]
        if sequences:
            lines += [f"## Fig. 7-8: evaluation sequences, binarized (seed {row['seed']})", "",
                      *[f"![sequence]({base}/{f})" for f in sequences[:3]], ""]
    path = directory / "reproduction.md"
    from manipipe.core.rundir import atomic_write_text

    atomic_write_text(path, "\n".join(lines))
    return path
