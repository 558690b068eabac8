"""A third application on the framework: the reach-cell task, its own distribution, run end to end.

``tests/data/reach_cell`` is written only against manipipe's public API: a perception, a
representation, a release rule and a task registered through a ``manipipe`` entry point. Installed
into a temporary target, it runs through ``manipipe run`` on MuJoCo (and on PyBullet, by changing only
``simulator.plugin``) with the built-in ``q_learning`` learner and ``random`` baseline, and passes the
contract-test kit, with no change to core or plugins.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

pytest.importorskip("mujoco")

COMPONENTS = {("perception", "gripper_cell"), ("representation", "cell_pair"), ("release", "stay"),
              ("task", "reach_cell")}


@pytest.fixture(scope="module")
def reach_cell(repo, tmp_path_factory):
    """The reach-cell distribution pip-installed into a target folder; returns (target, source copy, spec)."""
    target = tmp_path_factory.mktemp("site")
    source = tmp_path_factory.mktemp("build") / "reach_cell"
    shutil.copytree(repo / "tests" / "data" / "reach_cell", source)  # keep build artefacts out of the repo
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--disable-pip-version-check", "--target", str(target), str(source)],
        check=True, capture_output=True, text=True, timeout=300,
    )
    return target, source, source / "reach_cell.yaml"


@pytest.fixture(scope="module")
def reach_cell_run(reach_cell, manipipe_cmd, tmp_path_factory):
    """``manipipe run`` of the reach-cell spec: (completed process, run directory)."""
    target, _, spec = reach_cell
    out = tmp_path_factory.mktemp("runs")
    result = manipipe_cmd("run", str(spec), "--out", str(out), env={"PYTHONPATH": str(target)})
    runs = sorted(path for path in out.iterdir() if path.is_dir())
    return result, runs[0] if len(runs) == 1 else None


def test_plugins_lists_the_four_components_as_third_party(reach_cell, manipipe_cmd):
    target, _, _ = reach_cell
    result = manipipe_cmd("plugins", "--json", env={"PYTHONPATH": str(target)})
    assert result.returncode == 0, result.stderr
    rows = {(row["kind"], row["name"]): row for row in json.loads(result.stdout)}
    for key in COMPONENTS:
        row = rows[key]
        assert row["origin"] == "third-party" and row["status"] == "available", row
        assert row["distribution"] == "manipipe-reach-cell" and row["version"] == "0.1.0"
        assert row["plugin"] == "reach_cell"
    ours = {key for key, row in rows.items() if row["distribution"] == "manipipe-reach-cell"}
    assert ours == COMPONENTS  # the four components and nothing else


def test_the_spec_validates(reach_cell, manipipe_cmd):
    target, _, spec = reach_cell
    result = manipipe_cmd("validate", str(spec), env={"PYTHONPATH": str(target)})
    assert result.returncode == 0, result.stderr


def test_manipipe_run_trains_and_evaluates_on_mujoco(reach_cell_run):
    result, run_dir = reach_cell_run
    assert result.returncode == 0, result.stderr[-3000:]
    assert run_dir is not None and result.stdout.startswith(f"run directory: {run_dir}")
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text(encoding="utf-8").splitlines()]
    transitions = [row for row in rows if row["type"] == "transition"]
    assert {row["phase"] for row in transitions} == {"train", "evaluate"}
    assert all(isinstance(row["distance_cells"], float) and row["distance_cells"] >= 0 for row in transitions)
    assert all(row["move"] in ("ok", None) for row in transitions)  # None: a void move off the grid, not run
    assert sum(row["phase"] == "train" for row in transitions) == 80
    summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    evaluation = summary["evaluate"]
    assert set(evaluation) == {"q_learning", "random"}
    for name in evaluation:
        assert evaluation[name]["scenarios"] == 8
        assert evaluation[name]["simulator_faults"] == 0 and evaluation[name]["perception_failures"] == 0
    # The learner beats random on the held-out target cells (seeded: same spec, same numbers).
    assert evaluation["q_learning"]["success_within"]["12"] > evaluation["random"]["success_within"]["12"]


def test_its_own_kit_tests_pass(reach_cell):
    target, source, _ = reach_cell
    env = {**os.environ, "PYTHONPATH": str(target)}
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--import-mode=importlib",
         str(source / "tests")],
        cwd=source, env=env, capture_output=True, text=True, timeout=300, check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert " passed" in result.stdout and " failed" not in result.stdout


def test_the_same_spec_runs_on_pybullet_by_changing_only_the_simulator(reach_cell, manipipe_cmd, tmp_path):
    pytest.importorskip("pybullet")
    target, _, spec = reach_cell
    result = manipipe_cmd("run", str(spec), "--out", str(tmp_path), "-o", "simulator.plugin=pybullet",
                          env={"PYTHONPATH": str(target)})
    assert result.returncode == 0, result.stderr[-3000:]
    (run_dir,) = [path for path in tmp_path.iterdir() if path.is_dir()]
    summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    learner, baseline = summary["evaluate"]["q_learning"], summary["evaluate"]["random"]
    assert learner["simulator_faults"] == 0
    assert learner["success_within"]["12"] > baseline["success_within"]["12"]
