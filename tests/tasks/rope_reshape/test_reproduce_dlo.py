"""``manipipe reproduce dlo --quick``: the paper's evaluation as an ablation, end to end at smoke size.

Real MuJoCo (10-segment rope), the real TorchRL DQN and tabular Q-learning and the real baselines as
cells of their own (untrained), 3 seeds on 2 local workers. The reproduction is interrupted once some
runs have finished (SIGINT to the main process only): it writes a partial ``reproduction.md`` with the
command that continues it; that command finishes every run, the reproduction sets each policy's
success over the seeds beside the paper's on both protocols, draws the DQN's budget curve over the
seeds (grouped by the requested point) and links its Q-value montages and binarized sequences; the
demonstrations are recorded once per seed and replayed into the other learner.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

MANIPIPE = str(Path(sys.executable).with_name("manipipe"))
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}
POLICIES = ("dqn", "q_learning", "random", "random_free_point", "path_order", "oracle")


def _finished(directory: Path | None) -> int:
    if directory is None or not (directory / "ablation.json").is_file():
        return 0
    state = json.loads((directory / "ablation.json").read_text())  # written atomically
    return sum(r["status"] == "ok" for r in state["runs"])


def test_quick_reproduction_interrupted_then_resumed(tmp_path: Path, interrupt_manipipe) -> None:
    directory: Path | None = None

    def two_runs_finished() -> bool:
        nonlocal directory
        made = sorted(tmp_path.glob("reproduce_dlo-ablation-*"))
        directory = made[0] if made else None
        return _finished(directory) >= 2

    stopped = interrupt_manipipe(["reproduce", "dlo", "--quick", "--workers", "2", "--out", str(tmp_path)], env=ENV,
                                 wait_s=600, poll_s=0.5, ready=two_runs_finished)
    stdout, stderr = stopped.stdout, stopped.stderr
    assert stopped.returncode == 130, stderr[-3000:]
    assert directory is not None
    command = f"manipipe reproduce dlo --simulator mujoco --quick --workers 2 --resume {directory}"
    assert stderr.strip().splitlines()[-1].endswith(f"continue with: {command}"), stderr[-2000:]
    assert f"reproduction: {directory / 'reproduction.md'} (partial" in stdout
    partial = (directory / "reproduction.md").read_text()
    kept = _finished(directory)
    assert f"**Partial**: the reproduction was interrupted with {kept} of 18 runs finished" in partial
    assert f"`{command}`" in partial and "### Protocol `paper`" in partial

    done = subprocess.run([MANIPIPE, *command.split()[1:]], capture_output=True, text=True, env=ENV, timeout=900,
                          check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    state = json.loads((directory / "ablation.json").read_text())
    assert [(r["labels"]["policy"], r["seed"], r["status"]) for r in state["runs"]] == [
        (p, s, "ok") for p in POLICIES for s in (7, 8, 9)]
    for run in state["runs"]:  # the baselines are not trained; the learners are
        summary = json.loads((directory / run["run_dir"] / "summary.json").read_text())
        assert ("train" in summary) == (run["labels"]["policy"] in ("dqn", "q_learning")), run["key"]
        assert list(summary["evaluate"]) == [run["labels"]["policy"]]
    text = (directory / "reproduction.md").read_text()
    assert "Partial" not in text
    for protocol in ("paper", "held_out"):
        section = text.split(f"### Protocol `{protocol}`")[1].split("###")[0]
        for policy in POLICIES:
            assert f"| `{policy}` | 3 |" in section, section
        assert "paper (DQN" in section
    assert (directory / "figures" / "dqn_budget_curve.png").stat().st_size > 1000
    for point in (4, 8, 12):  # train.evaluate_at [4, 8], then the 6 + 6 transitions requested
        assert f"\n| {point} | 3 | " in text, text
    assert "## Fig. 4" in text and "## Fig. 7-8" in text
    for link in [line[line.index("(") + 1:-1] for line in text.splitlines() if line.startswith("![")]:
        assert (directory / link).is_file(), link
    recorded = sorted((tmp_path / "demonstrations").iterdir())
    assert len(recorded) == 3, "one demonstration log per seed, shared by both learners"
    replayed = [r for r in state["runs"] if r["labels"]["policy"] == "q_learning"]
    for run in replayed:
        assert "replaying" in (directory / "logs" / f"{run['key']}.log").read_text()


def _run(seed: int, curve: list[dict[str, Any]], requested: int) -> tuple[dict[str, Any], dict[str, Any]]:
    return ({"labels": {"policy": "dqn"}, "seed": seed},
            {"train": {"budget_curve": curve}, "_requested_transitions": requested})


def _point(points: list[int], transitions: int, rate: float, *, final: bool = False) -> dict[str, Any]:
    return {"points": points, "transitions": transitions, "final": final, "success_within": {"12": rate}}


def test_the_budget_curve_groups_seeds_by_the_requested_point() -> None:
    from manipipe.plugins.tasks.rope_reshape.reproduce import budget_points, budget_table

    runs = [_run(7, [_point([4], 5, 0.0), _point([12], 12, 0.5, final=True)], 12),
            _run(8, [_point([4], 5, 0.5), _point([12], 13, 1.0, final=True)], 12),
            _run(9, [_point([4], 6, 1.0), _point([12], 12, 0.5, final=True)], 12)]
    points = budget_points(runs)
    assert list(points) == [4, 12]
    assert points[4]["transitions"] == [5, 5, 6] and points[4]["success_within"]["12"] == [0.0, 50.0, 100.0]
    assert points[12]["seeds"] == [7, 8, 9]  # the final evaluation at 13 transitions is the requested 12's
    table = "\n".join(budget_table(runs))
    assert "| 4 | 3 | 5-6 | 50.0% [0.0%, 100.0%] |" in table
    assert "| 12 | 3 | 12-13 |" in table


def test_the_estimate_scales_the_reference_costs(tmp_path: Path) -> None:
    from manipipe.core.ablation import plan_ablation
    from manipipe.plugins.tasks.rope_reshape.reproduce import (
        MINUTES_PER_RUN,
        _runs_to_do,
        calibrate,
        estimate_minutes,
        spec_path,
    )

    plan = plan_ablation(spec_path())
    assert _runs_to_do(plan, None) == [p for p in POLICIES for _ in (7, 8, 9)]
    (tmp_path / "ablation.json").write_text(json.dumps({"runs": [
        {"cell": 0, "seed": 7, "status": "ok"}, {"cell": 5, "seed": 9, "status": "ok"},
        {"cell": 1, "seed": 8, "status": "failed"}]}))
    todo = _runs_to_do(plan, tmp_path)  # a resumed reproduction: only what is left
    assert todo.count("dqn") == 2 and todo.count("oracle") == 2 and todo.count("q_learning") == 3 and len(todo) == 16

    runs = ["dqn", "oracle"] * 3
    one = estimate_minutes(runs, 1, 1.0)
    assert one == 3 * (MINUTES_PER_RUN["dqn"] + MINUTES_PER_RUN["oracle"])
    assert estimate_minutes(runs, 1, 2.0) == 2 * one
    assert estimate_minutes(runs, 2, 1.0) == one / 2
    assert estimate_minutes(["oracle"], 8, 1.0) == MINUTES_PER_RUN["oracle"]  # one run cannot be split
    assert calibrate("mujoco") > 0.0
