"""Tabular learning on the conveyor with the real CLI, MuJoCo, OMPL: it beats random, and resumes after SIGKILL.

One condition (a cuboid at medium speed in the left lane) keeps the runs short.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

MANIPIPE = str(Path(sys.executable).with_name("manipipe"))
ONE_CONDITION = ["-o", "task.params.shapes=[cuboid]", "-o", "task.params.speeds=[medium]",
                 "-o", "task.params.alignments=[left]"]
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def _spec(repo: Path) -> str:
    return str(repo / "examples" / "conveyor_q_learning_mujoco.yaml")


def test_a_short_q_learning_run_beats_random(repo: Path, tmp_path: Path,
                                             cli: Callable[..., tuple[int, str, str]]) -> None:
    code, out, err = cli("run", _spec(repo), *ONE_CONDITION, "-o", "train.autonomous=50",
                         "-o", "policy.params.epsilon={start: 0.6, end: 0.05, steps: 40}",
                         "-o", "evaluate.scenarios=6", "-o", "evaluate.baselines=[random]", "--out", str(tmp_path))
    assert code == 0, err
    run_dir = Path(out.splitlines()[0].removeprefix("run directory: "))
    summary = json.loads((run_dir / "summary.json").read_text())
    learned = summary["evaluate"]["q_learning"]["success_within"]["2"]
    random = summary["evaluate"]["random"]["success_within"]["2"]
    assert learned > random and learned >= 0.8, (learned, random)
    assert summary["perception"]["shape"]["accuracy"] == 1.0
    report = (run_dir / "report.md").read_text()
    assert "paper Q-learning" in report and "true \\ perceived" in report


SMALL = [*ONE_CONDITION, "-o", "train.autonomous=12", "-o", "train.checkpoint_every=2", "-o", "evaluate.scenarios=2",
         "-o", "evaluate.baselines=[]"]


def _run(repo: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([MANIPIPE, "run", _spec(repo), *SMALL, *args], capture_output=True, text=True, cwd=repo,
                          env=ENV, timeout=600, check=False)


def _run_dir(stdout: str) -> Path:
    first = stdout.splitlines()[0]
    assert first.startswith("run directory: "), stdout
    return Path(first.removeprefix("run directory: ").removesuffix(" (resumed)"))


def _table(run_dir: Path) -> dict[str, np.ndarray]:
    with np.load(run_dir / "policy.ckpt", allow_pickle=False) as data:
        return {key: np.array(data[key]) for key in data.files}


def _rows(run_dir: Path) -> list[dict[str, object]]:
    rows = []
    for line in (run_dir / "metrics.jsonl").read_text().splitlines():
        row = json.loads(line)
        for key in ("wall_time", "planning_time"):  # wall-clock measurements
            row.pop(key, None)
        rows.append(row)
    return rows


def test_resume_after_sigkill_gives_the_same_q_table(repo: Path, tmp_path: Path) -> None:
    straight = _run(repo, "--out", str(tmp_path / "straight"))
    assert straight.returncode == 0, straight.stderr
    process = subprocess.Popen([MANIPIPE, "run", _spec(repo), *SMALL, "--out", str(tmp_path / "killed")],
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=repo, env=ENV)
    assert process.stdout is not None
    killed = _run_dir(process.stdout.readline())
    deadline = time.monotonic() + 300
    marker = killed / "checkpoints" / "training.ckpt"
    while not marker.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=60)
    if process.returncode != -signal.SIGKILL or (killed / "summary.json").exists():
        pytest.fail("the run must be killed midway")
    resumed = _run(repo, "--resume", str(killed))
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming q_learning at transition" in resumed.stderr
    a, b = _table(_run_dir(straight.stdout)), _table(killed)
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert _rows(_run_dir(straight.stdout)) == _rows(killed)
