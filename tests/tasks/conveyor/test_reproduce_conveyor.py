"""``manipipe reproduce conveyor``: the conveyor paper's protocol behind the core's ``reproduce`` command.

Real MuJoCo jobs in real worker processes (``--quick``): every table and figure, bad ``--out`` and
``--resume`` as one line, and an interrupt (SIGINT to the main process only, as ``timeout -s INT``
sends it) that ends the workers, keeps the finished jobs and prints the command whose ``--resume``
completes the same tables an uninterrupted run gives.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

MANIPIPE = str(Path(sys.executable).with_name("manipipe"))
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}
QUICK = ["reproduce", "conveyor", "--simulator", "mujoco", "--quick", "--workers", "2"]
COMPARED = ("individual", "random", "curves", "perception")
"""The tables' parts that depend on the jobs alone (not on wall times)."""


def test_reproduce_lists_both_papers() -> None:
    listed = subprocess.run([MANIPIPE, "reproduce", "--help"], capture_output=True, text=True, check=False)
    assert listed.returncode == 0
    assert re.search(r"conveyor\s+the conveyor paper's Tables I-VII", listed.stdout)
    assert re.search(r"dlo\s+the DLO reshaping paper", listed.stdout)
    bare = subprocess.run([MANIPIPE, "reproduce"], capture_output=True, text=True, check=False)
    assert bare.returncode == 2 and "NAME" in bare.stderr
    helped = subprocess.run([MANIPIPE, "reproduce", "conveyor", "--help"], capture_output=True, text=True,
                            check=False)
    assert "default: runs/conveyor_tables" in " ".join(helped.stdout.split())
    assert "--resume DIR" in helped.stdout


def test_bad_workers_is_one_line(cli) -> None:
    code, _, err = cli("reproduce", "conveyor", "--quick", "--workers", "0")
    assert code == 2
    assert err.strip() == "manipipe: error: --workers must be at least 1, got 0"


def test_bad_out_and_resume_are_one_line(cli, tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    full = tmp_path / "full"
    full.mkdir()
    (full / "something").write_text("x")
    cases = [
        (["--out", str(afile)], f"--out {afile}: cannot write the reproduction there ({afile} is a file, not a "),
        (["--out", str(afile / "below")], f"cannot write the reproduction there ({afile} is a file, not a folder)"),
        (["--out", "/proc/x"], "--out /proc/x: cannot write the reproduction there (a virtual file system)"),
        (["--out", str(full)], f"--out {full}: not empty; continue the reproduction there with --resume {full}"),
        (["--resume", str(full)], f"--resume {full}: not a conveyor reproduction's directory"),
        (["--resume", str(tmp_path / "nothing")], "not a conveyor reproduction's directory"),
        (["--out", str(tmp_path / "new"), "--resume", str(full)], "--out and --resume"),
    ]
    for arguments, message in cases:
        code, _, err = cli("reproduce", "conveyor", "--quick", *arguments)
        assert code == 2, (arguments, err)
        assert len(err.strip().splitlines()) == 1 and err.startswith("manipipe: error: ") and message in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "full"]  # nothing left behind
    assert [p.name for p in full.iterdir()] == ["something"]


def test_the_estimate_counts_every_job_and_the_workers() -> None:
    from manipipe.plugins.tasks.conveyor.protocol import (
        Calibration,
        FullSize,
        _jobs,
        estimate_line,
        estimate_seconds,
        job_episodes,
    )

    jobs = _jobs("mujoco", FullSize, ("q_learning", "sarsa"))
    kinds = {job.kind for job in jobs}
    assert kinds == {"condition", "curve", "cases"}
    per_episode = Calibration(episode_s=1.0, job_s=0.0)
    one = estimate_seconds(jobs, per_episode, 1)
    assert one == sum(job_episodes(job) for job in jobs)
    cases = [job for job in jobs if job.kind == "cases"]
    assert sum(job_episodes(job) for job in cases) == len(cases) * (54 + 5 * 50 * 2)  # Table VII on both engines
    assert sum(job_episodes(job) for job in jobs if job.kind == "curve") == 2 * 2 * 3 * 270  # Fig. 9-10
    assert estimate_seconds(jobs, per_episode, 4) < one / 2
    with_setup = estimate_seconds(jobs, Calibration(episode_s=1.0, job_s=10.0), 1)
    assert with_setup == one + 10.0 * len(jobs)
    line = estimate_line("mujoco", jobs, jobs, per_episode, 2, Path("out"))
    assert f"{len(jobs)} jobs" in line and "reward-scheme (Fig. 9-10)" in line and "Table VII" in line
    assert "on this machine" in line and "estimate" in line


def test_calibration_times_a_real_job_here() -> None:
    from manipipe.plugins.tasks.conveyor.protocol import calibrate

    measured = calibrate("mujoco")
    assert measured.episode_s > 0.0 and measured.job_s >= 0.0


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("conveyor") / "tables"
    done = subprocess.run([MANIPIPE, *QUICK, "--out", str(out)], capture_output=True, text=True, env=ENV,
                          timeout=600, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"tables: {out / 'tables.md'}" in done.stdout
    return out


def test_quick_conveyor_reproduction_writes_every_table_and_figure(uninterrupted: Path) -> None:
    markdown = (uninterrupted / "tables.md").read_text()
    for number in ("I", "II", "III", "IV", "V", "VI"):
        assert re.search(rf"^## Table {number}: ", markdown, re.MULTILINE), number
    assert "## Table VII" in markdown and "## Targets" in markdown and "## Perception" in markdown
    assert "no numbers" in markdown and "the variant trained with negative and bonus rewards" in markdown
    tables = json.loads((uninterrupted / "tables.json").read_text())
    for entry in tables["curves"].values():
        assert entry["train_success"]["n"] == 1
    for learner in ("q_learning", "sarsa"):
        figure = uninterrupted / "figures" / f"reward_schemes_{learner}.png"
        assert figure.stat().st_size > 1000 and f"]({figure.relative_to(uninterrupted).as_posix()})" in markdown
    jobs = [json.loads(line) for line in (uninterrupted / "jobs.jsonl").read_text().splitlines()]
    curves = [j["train_curve"] for j in jobs if j["job"]["kind"] == "curve"]
    assert curves and all(len(c) >= 6 for c in curves)  # a window of a third: several points per curve


def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _journal(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines()] if path.is_file() else []


def test_an_interrupt_ends_the_workers_keeps_the_finished_jobs_and_resumes(uninterrupted: Path, tmp_path: Path,
                                                                           interrupt_manipipe) -> None:
    out = tmp_path / "tables"
    workers: list[int] = []

    def list_workers(process: subprocess.Popen[str]) -> None:
        workers.extend(_children(process.pid))
        assert workers, "no worker processes"

    stopped = interrupt_manipipe([*QUICK, "--out", str(out)], env=ENV, wait_s=400, finish_s=60, poll_s=0.2,
                                 ready=lambda: len(_journal(out / "jobs.jsonl")) >= 2, before=list_workers)
    stdout, stderr = stopped.stdout, stopped.stderr
    assert stopped.returncode == 130, stderr[-2000:]
    command = f"manipipe reproduce conveyor --simulator mujoco --quick --workers 2 --resume {out}"
    assert stderr.strip().splitlines()[-1] == f"manipipe: interrupted; continue with: {command}"
    deadline = time.monotonic() + 10
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in workers), "worker processes outlived the interrupt"
    kept = _journal(out / "jobs.jsonl")
    total = len(_journal(uninterrupted / "jobs.jsonl"))
    assert 2 <= len(kept) < total
    assert f"kept: {len(kept)} of {total} jobs finished" in stdout
    assert not (out / "tables.md").exists()
    # Rerunning without --resume is refused; the printed command finishes the rest, running no kept job again.
    refused = subprocess.run([MANIPIPE, *QUICK, "--out", str(out)], capture_output=True, text=True, env=ENV,
                             check=False)
    assert refused.returncode == 2 and f"--resume {out}" in refused.stderr
    resumed = subprocess.run([MANIPIPE, *command.split()[1:]], capture_output=True, text=True, env=ENV,
                             timeout=600, check=False)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    journal = _journal(out / "jobs.jsonl")
    assert journal[: len(kept)] == kept and len(journal) == total
    ours = json.loads((out / "tables.json").read_text())
    theirs = json.loads((uninterrupted / "tables.json").read_text())
    for part in COMPARED:
        assert ours[part] == theirs[part], part


def test_resume_takes_a_journal_written_before_the_state_file(uninterrupted: Path, tmp_path: Path) -> None:
    legacy, foreign = tmp_path / "legacy", tmp_path / "foreign"
    lines = (uninterrupted / "jobs.jsonl").read_text().splitlines()
    for directory in (legacy, foreign):
        directory.mkdir()
        (directory / "jobs.jsonl").write_text("\n".join(lines) + "\n")
    other = json.loads(lines[0])
    other["job"]["seed"] = 99
    (foreign / "jobs.jsonl").write_text("\n".join([*lines, json.dumps(other)]) + "\n")
    done = subprocess.run([MANIPIPE, *QUICK, "--resume", str(legacy)], capture_output=True, text=True, env=ENV,
                          timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "0 to run" in done.stderr and (legacy / "reproduction.json").is_file()
    ours = json.loads((legacy / "tables.json").read_text())
    theirs = json.loads((uninterrupted / "tables.json").read_text())
    assert all(ours[part] == theirs[part] for part in COMPARED)
    refused = subprocess.run([MANIPIPE, *QUICK, "--resume", str(foreign)], capture_output=True, text=True, env=ENV,
                             timeout=300, check=False)
    assert refused.returncode == 2 and "not a conveyor reproduction's directory" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1 and not (foreign / "reproduction.json").exists()
