"""An ablation's tables and charts from its runs' records: every metric, the best cell marked only where it wins.

The records are what a sweep of the spec below would write (the spec itself is planned for real);
the per-step metrics are read from a ``metrics.jsonl`` in the loop's own format.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

SPEC = """\
name: report
seed: 3
simulator: {plugin: mujoco}
perception: {plugin: proximity}
representation: {plugin: phase_tuple}
policy: {plugin: q_learning}
release: {plugin: bin}
planner: {plugin: ik}
task: {plugin: conveyor_pick_place}
evaluate: {scenarios: 2, max_steps: 2, milestones: [2]}
ablate:
  axes:
    - {path: policy.params.alpha, values: [0.1, 0.5, 0.9]}
  seeds: [1, 2]
"""


@pytest.fixture(scope="module")
def plan(tmp_path_factory: pytest.TempPathFactory) -> Any:
    from manipipe.core.ablation import plan_ablation

    path = tmp_path_factory.mktemp("report") / "spec.yaml"
    path.write_text(SPEC)
    return plan_ablation(path)


def _rows(plan: Any, success: list[float], steps: list[float]) -> list[dict[str, Any]]:
    from manipipe.core.ablation_report import run_metrics

    rows = []
    for cell in plan.cells:
        for seed in plan.seeds:
            summary = {"evaluate_protocol": "held_out", "evaluate": {"q_learning": {
                "policy": "q_learning", "scenarios": 2, "success_within": {"2": success[cell.index]},
                "void_grasps": 0, "failures": {"grasp_failed": 1} if cell.index == 0 else {}}}}
            metrics, curves = run_metrics(summary, "q_learning",
                                          {"held_out": {"q_learning": {"placed": steps[cell.index]}}})
            rows.append({"key": f"{cell.slug}-seed{seed}", "cell": cell.index, "cell_name": cell.name,
                         "labels": cell.labels, "seed": seed, "run_dir": f"runs/{cell.slug}-seed{seed}",
                         "status": "ok", "reason": None, "metrics": metrics, "curves": curves})
    return rows


def _section(report: str, metric: str) -> str:
    return report.split(f"### held_out: {metric}\n", 1)[1].split("### ", 1)[0]


def _bold(section: str) -> int:
    """How many table entries are marked best."""
    return len(re.findall(r"\| \*\*", section))


def test_every_table_has_its_chart_and_the_best_is_marked_only_where_it_wins(plan: Any, tmp_path: Path) -> None:
    from manipipe.core.ablation_report import write_results

    report = write_results(tmp_path, plan, _rows(plan, [0.5, 1.0, 1.0], [0.25, 0.5, 0.75])).read_text()
    tables = re.findall(r"^### held_out: (\S+)$", report, flags=re.M)
    assert tables == ["success_within_2", "void_grasps", "failures_grasp_failed", "step_mean_placed"]
    for metric in tables:
        section = _section(report, metric)
        assert f"![held_out {metric}](figures/held_out_{metric}.png)" in section
        assert (tmp_path / "figures" / f"held_out_{metric}.png").stat().st_size > 1000
    success = _section(report, "success_within_2")
    assert _bold(success) == 2, "the two tied best cells bold, the worse one not"
    assert "| 0 | 0.1 | 0.500" in success
    assert _bold(_section(report, "void_grasps")) == 0, "every cell ties: none is best"
    failures = _section(report, "failures_grasp_failed")
    assert "| 1 | 0.5 | **0.000" in failures and "| 0 | 0.1 | 1.000" in failures, "fewer failures are better"
    assert _bold(_section(report, "step_mean_placed")) == 0, "a task's step metric has no known direction"


def test_the_csv_has_every_metric_and_zero_for_a_cause_not_met(plan: Any, tmp_path: Path) -> None:
    from manipipe.core.ablation_report import write_csv

    lines = write_csv(tmp_path, plan, _rows(plan, [0.5, 1.0, 1.0], [0.25, 0.5, 0.75])).read_text().splitlines()
    header = lines[0].split(",")
    assert header[6:] == ["held_out.policy.success_within_2", "held_out.policy.void_grasps",
                          "held_out.policy.failures_grasp_failed", "held_out.policy.step_mean_placed"]
    assert [line.split(",")[8] for line in lines[1:]] == ["1.0", "1.0", "0.0", "0.0", "0.0", "0.0"]


def test_step_metrics_are_the_tasks_own_averaged_over_evaluation_steps(tmp_path: Path) -> None:
    from manipipe.core.ablation_report import step_metric_means

    def step(phase: str, policy: str, placed: float, **more: Any) -> dict[str, Any]:
        return {"type": "transition", "phase": phase, "protocol": "held_out", "policy": policy, "scenario": "s",
                "goal": "g", "step": 0, "action": 3, "cell": [0, 3], "reward": 1.0, "placed": placed,
                "planning_time": 0.123, "void_grasp": False, "perception_failed": False, "fault": None,
                "terminated": False, "truncated": False, "release_rotation": 0.5, "pick": "ok", "sim_time": 1.5,
                "wall_time": 0.2, "learn_td_error": 3.0, **more}

    records = [step("train", "q_learning", 9.0), step("evaluate", "q_learning", 1.0, clock=2.0),
               step("evaluate", "q_learning", 0.0, clock=4.0), step("evaluate", "random", 0.5),
               {"type": "episode", "phase": "evaluate", "policy": "q_learning", "steps": 2}]
    path = tmp_path / "metrics.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in records) + '{"type": "transi')  # a line cut by a kill
    assert step_metric_means(path) == {"held_out": {"q_learning": {"placed": 0.5, "clock": 3.0},
                                                    "random": {"placed": 0.5}}}
    assert step_metric_means(tmp_path / "missing.jsonl") == {}
