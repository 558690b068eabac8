"""``manipipe reproduce dlo``: the DLO reshaping paper's evaluation with one command.

An ablation (:mod:`manipipe.core.ablation`) of ``reproduce_dlo.yaml`` (shipped beside this module):
the TorchRL DQN and tabular Q-learning, each trained with the paper's protocol (200 demonstrated and
300 autonomous transitions), x 3 seeds, on both protocols (the paper's 30 targets from new initial
shapes, and held-out poses). The DQN's runs also evaluate random, random_free_point, path_order and
the oracle on the same scenarios; Q-learning's runs evaluate only it (``mode: zip``, an axis over
``evaluate.baselines``). The demonstrations are recorded once per seed and replayed into both
learners (``OUT/demonstrations``). Beside the ablation's own report it writes ``reproduction.md``:

- the success table (mean [min, max] over seeds within 12 and 18 steps, per protocol and policy)
  beside the paper's 76.7 % / 86.7 %;
- Fig. 4: the DQN's Q-value maps over its evaluation episodes (the runs' montages);
- Fig. 7-8: the binarized image sequences of its evaluation episodes;
- the DQN's success against its training budget (after 200, 350 and 500 transitions, mean and
  min-max over seeds) beside the paper's point at 500.

``--quick`` shrinks every budget (10-segment rope, 128x80 camera, 6 + 6 transitions, 2 scenarios
of 3 steps): a smoke run of a few minutes, used in a test; its numbers mean nothing.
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
DQN_AXIS = "ablate.axes.1.values.0.params"
QUICK = ["task.params.scene.rope.segments=10", "task.params.scene.camera.width=128",
         "task.params.scene.camera.height=80", "train.demonstrations=6", "train.autonomous=6",
         "train.change_target_every=4", "train.evaluate_at=[4,8]", "train.checkpoint_every=4",
         f"{DQN_AXIS}.channels=8", f"{DQN_AXIS}.batch_size=8", f"{DQN_AXIS}.learn_starts=4",
         "evaluate.scenarios=2", "evaluate.max_steps=3", "evaluate.milestones=[2,3]", "evaluate.figures=1",
         "ablate.axes.0.values.0=[random,random_free_point]"]
"""The ``--quick`` overrides: every budget a smoke run's."""
MINUTES_PER_RUN = {"dqn": 100.0, "q_learning": 25.0}
"""Wall minutes of one full run on one core of the 2-core development machine (MuJoCo), from measured parts:
the DQN's paper-budget run 27 min (24 training, most of it the oracle demonstrator's lookahead) plus its
second protocol, and the oracle baseline's ~70 s per scenario on 2 x 30 scenarios; Q-learning replays the
recorded demonstrations and evaluates itself alone."""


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


def run(args: argparse.Namespace) -> int:
    """Run the reproduction; its exit code (1 when a run failed)."""
    import os

    from manipipe.core.ablation import plan_ablation, run_ablation
    from manipipe.core.errors import InputError

    if args.resume is not None and args.out is not None:
        raise InputError("--out and --resume: a resumed reproduction stays in its own directory; give one of them")
    plan = plan_ablation(spec_path(), overrides=_overrides(args))
    workers = args.workers or os.cpu_count() or 1
    if not args.quick:
        minutes = sum(MINUTES_PER_RUN.get(cell.labels["policy"], 100.0) for cell in plan.cells) * len(plan.seeds)
        print(f"reproduce dlo on {args.simulator}: {len(plan.cells)} learners x {len(plan.seeds)} seeds = "
              f"{len(plan.cells) * len(plan.seeds)} runs, about {math.ceil(minutes / 60 / workers * 10) / 10} h on "
              f"{workers} worker{'s' if workers != 1 else ''} of this project's 2-core development machine "
              "(--quick: minutes)", file=sys.stderr, flush=True)
    out = args.out or Path("runs")
    again = ["manipipe", "reproduce", "dlo", "--simulator", args.simulator, *(["--quick"] if args.quick else [])]
    result = run_ablation(plan, out=out, workers=args.workers, executor=args.executor, address=args.address,
                          resume=args.resume, demonstrations=(args.resume or out) / "demonstrations",
                          resume_command=" ".join(shlex.quote(w) for w in again) + " --resume {directory}")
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
        if row["status"] == "ok" and path.is_file():
            found.append((row, json.loads(path.read_text(encoding="utf-8"))))
    return found


def success_table(runs: Sequence[tuple[Mapping[str, Any], dict[str, Any]]]) -> list[str]:
    """Markdown: per protocol and policy, success within each milestone over the seeds, beside the paper."""
    protocols: dict[str, dict[str, dict[str, list[float]]]] = {}
    milestones: list[str] = []
    for row, summary in runs:
        learner = str(row["labels"]["policy"])
        by_protocol = summary.get("evaluate_protocols") or {summary["evaluate_protocol"]: summary["evaluate"]}
        for protocol, policies in by_protocol.items():
            table = protocols.setdefault(protocol, {})
            for name, result in policies.items():
                if name != learner and learner != "dqn":  # the fixed baselines once: from the DQN's runs
                    continue
                for milestone, rate in result["success_within"].items():
                    table.setdefault(name, {}).setdefault(milestone, []).append(float(rate))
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


def budget_figure(runs: Sequence[tuple[Mapping[str, Any], dict[str, Any]]], path: Path) -> Path | None:
    """The DQN's success against its training budget over the seeds (mean, min-max band), the paper's point."""
    curves = [summary["train"]["budget_curve"] for row, summary in runs
              if row["labels"]["policy"] == "dqn" and summary.get("train", {}).get("budget_curve")]
    if not curves:
        return None
    from manipipe.core.figures import pyplot, save_figure

    plt = pyplot()
    fig, axis = plt.subplots(figsize=(5.5, 3.6))
    milestones = list(curves[0][0]["success_within"])
    for milestone in milestones:
        points: dict[int, list[float]] = {}
        for curve in curves:
            for entry in curve:
                points.setdefault(int(entry["transitions"]), []).append(100.0 * float(entry["success_within"]
                                                                                         [milestone]))
        xs = sorted(points)
        means = [sum(points[x]) / len(points[x]) for x in xs]
        line = axis.plot(xs, means, marker="o", label=f"DQN, within {milestone}")[0]
        axis.fill_between(xs, [min(points[x]) for x in xs], [max(points[x]) for x in xs], color=line.get_color(),
                          alpha=0.15)
        if int(milestone) in PAPER_RESULTS:
            axis.plot([PAPER_TRANSITIONS], [100.0 * PAPER_RESULTS[int(milestone)]], marker="*", markersize=12,
                      color=line.get_color(), linestyle="none", label=f"paper, within {milestone}")
    axis.set_xlabel("training transitions")
    axis.set_ylabel("solved (%)")
    axis.set_ylim(0, 100)
    axis.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def write_reproduction(directory: Path, rows: Sequence[Mapping[str, Any]], seeds: Sequence[int]) -> Path:
    """Write ``reproduction.md`` (and its budget figure) in the ablation directory; returns its path."""
    runs = _summaries(directory, rows)
    lines = ["# The DLO reshaping paper, reproduced", "",
             f"An ablation over the learners x seeds {', '.join(map(str, seeds))} "
             f"([report.md](report.md): every metric; `runs/`: every run). {len(runs)} of {len(rows)} runs "
             "finished. Success: rho > 0.9 on the simulator's rope within the step budget; mean [min, max] over "
             "the seeds.", "", "## Success (the paper's Sec. VI beside ours)", "", *success_table(runs)]
    figure = budget_figure(runs, directory / "figures" / "dqn_budget_curve.png")
    if figure is not None:
        lines += ["## The DQN against its training budget", "", "![budget](figures/dqn_budget_curve.png)", ""]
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
