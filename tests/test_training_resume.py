"""A DQN run killed with SIGKILL midway and resumed gives the numbers of an uninterrupted run.

Real MuJoCo (10-segment rope, 128x80 camera), real TorchRL DQN (8 channels, batch 8), the real CLI in
subprocesses: one run straight through; one killed (SIGKILL) right after its first training
checkpoint (taken on a rope kept across targets: it carries the simulator's state), one killed right
after its first evaluated episode, each continued with
``manipipe run SPEC --resume RUN_DIR``. Every logged number, the final network and the evaluation
must be identical.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

MANIPIPE = str(Path(sys.executable).with_name("manipipe"))
SMALL = [
    "-o", "task.params.scene.rope.segments=10",
    "-o", "task.params.scene.camera.width=128", "-o", "task.params.scene.camera.height=80",
    "-o", "train.demonstrations=6", "-o", "train.autonomous=8", "-o", "train.checkpoint_every=3",
    "-o", "train.change_target_every=4", "-o", "train.updates_per_transition=2", "-o", "train.evaluate_at=[5]",
    "-o", "policy.params.channels=8", "-o", "policy.params.batch_size=8", "-o", "policy.params.learn_starts=4",
    "-o", "evaluate.scenarios=2", "-o", "evaluate.max_steps=2", "-o", "evaluate.milestones=[1,2]",
    "-o", "evaluate.figures=1",
    "-o", "evaluate.baselines=[random]",
]
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def _spec(repo: Path) -> str:
    return str(repo / "examples" / "dlo_reshape_dqn.yaml")


def _run(repo: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([MANIPIPE, "run", _spec(repo), *SMALL, *args], capture_output=True, text=True,
                          cwd=repo, env=ENV, timeout=600, check=False)


def _run_dir(stdout: str) -> Path:
    first = stdout.splitlines()[0]
    assert first.startswith("run directory: "), stdout
    return Path(first.removeprefix("run directory: ").removesuffix(" (resumed)"))


def _transitions(run_dir: Path) -> list[dict[str, object]]:
    """Every logged record without its wall-clock fields."""
    records = []
    for line in (run_dir / "metrics.jsonl").read_text().splitlines():
        record = json.loads(line)
        record.pop("wall_time", None)
        records.append(record)
    return records


def _network(run_dir: Path) -> dict[str, torch.Tensor]:
    payload = torch.load(run_dir / "policy.ckpt", weights_only=True)
    return payload["state"]["loss_module"]


def _kill_after(repo: Path, out: Path, marker: str, *args: str) -> Path:
    """Start a run, SIGKILL it as soon as ``RUN_DIR/marker`` exists; returns the run directory."""
    process = subprocess.Popen([MANIPIPE, "run", _spec(repo), *SMALL, *args, "--out", str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=repo, env=ENV)
    assert process.stdout is not None
    run_dir = _run_dir(process.stdout.readline())
    deadline = time.monotonic() + 300
    while not (run_dir / marker).exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=60)
    assert process.returncode == -signal.SIGKILL
    assert (run_dir / marker).exists() and not (run_dir / "summary.json").exists(), "the run must be killed midway"
    return run_dir


@pytest.fixture(scope="module")
def runs(repo: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("resume")
    straight = _run(repo, "--out", str(root / "straight"))
    assert straight.returncode == 0, straight.stderr
    in_training = _kill_after(repo, root / "killed-training", "checkpoints/training.ckpt")
    checkpoint = torch.load(in_training / "checkpoints" / "training.ckpt", weights_only=True)["trainer"]
    killed_at = checkpoint["transitions"]
    assert 0 < killed_at < 14
    assert checkpoint["scene"] is not None, "the checkpoint must be taken on a kept rope (train.keep_scene)"
    resumed = _run(repo, "--resume", str(in_training))
    assert resumed.returncode == 0, resumed.stderr
    assert _run_dir(resumed.stdout) == in_training
    assert f"resuming dqn at transition {killed_at}" in resumed.stderr
    in_evaluation = _kill_after(repo, root / "killed-evaluation", "checkpoints/evaluation.json")
    done = json.loads((in_evaluation / "checkpoints" / "evaluation.json").read_text())["records"]
    assert sum(r is not None for rs in done.values() for r in rs) < 4
    resumed = _run(repo, "--resume", str(in_evaluation))
    assert resumed.returncode == 0, resumed.stderr
    return {"straight": _run_dir(straight.stdout), "training": in_training, "evaluation": in_evaluation}


@pytest.mark.parametrize("killed", ["training", "evaluation"])
def test_resumed_run_repeats_the_uninterrupted_numbers(runs: dict[str, Path], killed: str) -> None:
    straight, resumed = runs["straight"], runs[killed]
    a, b = _transitions(straight), _transitions(resumed)
    assert len([r for r in a if r["type"] == "transition" and r["phase"] == "train"]) == 14
    assert a == b
    for key, value in _network(straight).items():
        torch.testing.assert_close(_network(resumed)[key], value, rtol=0, atol=0)
    sa = json.loads((straight / "summary.json").read_text())
    sb = json.loads((resumed / "summary.json").read_text())
    assert sa["evaluate"] == sb["evaluate"]
    assert sa["train"]["transitions"] == sb["train"]["transitions"] == 14
    assert len(sa["train"]["budget_curve"]) == 2 and sa["train"]["budget_curve"][0]["transitions"] >= 5
    assert sa["train"]["budget_curve"] == sb["train"]["budget_curve"]
    assert sorted(sa["figures"]) == sorted(sb["figures"])
    assert all((resumed / f).is_file() for f in sb["figures"])


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _episodes(run_dir: Path) -> list[str]:
    """The logged rows as sorted text: with worker processes episodes finish in any order."""
    return sorted(json.dumps(row, sort_keys=True) for row in _transitions(run_dir))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the worker processes from /proc")
def test_evaluation_in_worker_processes_gives_the_same_numbers_and_resumes(runs: dict[str, Path], repo: Path,
                                                                          tmp_path: Path) -> None:
    """``--workers 2``: killed (SIGKILL) after its first evaluated episode, its workers end with it; resumed, the
    evaluation, the budget curve and every logged row equal the run in one process."""
    process = subprocess.Popen([MANIPIPE, "run", _spec(repo), *SMALL, "--workers", "2", "--out", str(tmp_path)],
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=repo, env=ENV)
    assert process.stdout is not None
    run_dir = _run_dir(process.stdout.readline())
    marker = run_dir / "checkpoints" / "evaluation.json"
    deadline = time.monotonic() + 300
    while not marker.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    workers = _children(process.pid)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=60)
    assert marker.exists() and not (run_dir / "summary.json").exists(), "the run must be killed in its evaluation"
    assert len(workers) >= 2, "the evaluation runs in worker processes"
    deadline = time.monotonic() + 20
    while any(Path(f"/proc/{pid}").exists() for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(Path(f"/proc/{pid}").exists() for pid in workers), "a worker outlived its killed parent"
    done = json.loads(marker.read_text())["records"]
    assert sum(r is not None for rs in done.values() for r in rs) < 8
    resumed = _run(repo, "--workers", "2", "--resume", str(run_dir))
    assert resumed.returncode == 0, resumed.stderr
    straight = runs["straight"]
    assert _episodes(run_dir) == _episodes(straight)
    sa = json.loads((straight / "summary.json").read_text())
    sb = json.loads((run_dir / "summary.json").read_text())
    assert sa["evaluate"] == sb["evaluate"] and sa["evaluate_protocols"] == sb["evaluate_protocols"]
    assert sa["train"]["budget_curve"] == sb["train"]["budget_curve"]
    assert sorted(sa["figures"]) == sorted(sb["figures"])
    assert all((run_dir / f).is_file() for f in sb["figures"])


def test_workers_must_be_one_or_more(repo: Path, tmp_path: Path) -> None:
    refused = _run(repo, "--workers", "0", "--out", str(tmp_path))
    assert refused.returncode == 2
    message = "manipipe: error: --workers 0: the number of evaluation processes must be 1 or more"
    assert refused.stderr.strip() == message
    assert "Traceback" not in refused.stderr and not list(tmp_path.iterdir())


def test_resume_refuses_another_spec_and_a_corrupt_checkpoint(runs: dict[str, Path], repo: Path,
                                                               tmp_path: Path) -> None:
    run_dir = runs["training"]
    other = _run(repo, "-o", "train.autonomous=9", "--resume", str(run_dir))
    assert other.returncode == 2
    lines = other.stderr.strip().splitlines()
    assert len(lines) == 1 and "another spec" in lines[0] and "train" in lines[0], other.stderr
    not_a_run = _run(repo, "--resume", str(tmp_path))
    assert not_a_run.returncode == 2 and "not a run directory" in not_a_run.stderr
    assert "Traceback" not in not_a_run.stderr
    copy = tmp_path / "copy"
    (copy / "checkpoints").mkdir(parents=True)
    (copy / "spec.yaml").write_text((run_dir / "spec.yaml").read_text())
    (copy / "checkpoints" / "training.ckpt").write_bytes(b"\x00corrupt" * 10)
    corrupt = _run(repo, "--resume", str(copy))
    assert corrupt.returncode == 2
    assert "not a training checkpoint: the file is truncated or corrupt" in corrupt.stderr
    assert "Traceback" not in corrupt.stderr and len(corrupt.stderr.strip().splitlines()) == 1


# A checkpoint inside the demonstration phase: the first goal changes after 4 transitions, 2 before the
# 6 demonstrations end (the scene is reset there too: keep_scene_for=2).
RECORDING = ["-o", "train.keep_scene_for=2", "-o", "train.autonomous=2", "-o", "train.evaluate_at=[]",
             "-o", "evaluate.scenarios=1", "-o", "evaluate.baselines=[]"]


def _log(directory: Path) -> str:
    """The one demonstration log in ``directory``, as comparable text."""
    from manipipe.core.checkpoints import from_safe, read_checkpoint

    def timeless(value: object) -> object:  # wall-clock fields differ between any two runs
        if isinstance(value, dict):
            return {k: timeless(v) for k, v in value.items() if k != "wall_time"}
        return [timeless(v) for v in value] if isinstance(value, list) else value

    (path,) = directory.glob("demonstrations-*.ckpt")
    payload = read_checkpoint(path)
    return json.dumps(timeless({"episodes": from_safe(payload["episodes"]), "end": from_safe(payload["end"])}),
                      default=lambda a: a.tolist(), sort_keys=True)


def _killed_in_the_demonstrations(repo: Path, out: Path, *args: str) -> Path:
    run_dir = _kill_after(repo, out, "checkpoints/training.ckpt", *RECORDING, *args)
    at = torch.load(run_dir / "checkpoints" / "training.ckpt", weights_only=True)["trainer"]["transitions"]
    assert 0 < at < 6, "the run must be killed inside its demonstrations"
    return run_dir


def test_a_recording_killed_midway_resumes_into_the_log_of_an_uninterrupted_one(repo: Path, tmp_path: Path) -> None:
    straight = _run(repo, *RECORDING, "--out", str(tmp_path / "straight"), "--demonstrations", str(tmp_path / "a"))
    assert straight.returncode == 0, straight.stderr
    killed = _killed_in_the_demonstrations(repo, tmp_path / "killed", "--demonstrations", str(tmp_path / "b"))
    assert not list((tmp_path / "b").glob("*.ckpt")), "the log is written when the demonstration phase ends"
    resumed = _run(repo, *RECORDING, "--resume", str(killed), "--demonstrations", str(tmp_path / "b"))
    assert resumed.returncode == 0, resumed.stderr
    # Every demonstration is in the log, the ones acted before the kill included, as recorded straight through.
    assert _log(tmp_path / "b") == _log(tmp_path / "a")
    assert _transitions(killed) == _transitions(_run_dir(straight.stdout))


def test_resuming_an_unrecorded_demonstration_phase_into_a_log_is_refused(repo: Path, tmp_path: Path) -> None:
    killed = _killed_in_the_demonstrations(repo, tmp_path / "killed")
    refused = _run(repo, *RECORDING, "--resume", str(killed), "--demonstrations", str(tmp_path / "logs"))
    assert refused.returncode == 2, refused.stderr
    lines = refused.stderr.strip().splitlines()
    assert len(lines) == 1 and "without recording them" in lines[0] and "Traceback" not in refused.stderr
    assert not list((tmp_path / "logs").glob("*.ckpt"))


def test_ctrl_c_checkpoints_at_the_episode_end_and_says_how_to_resume(runs: dict[str, Path], repo: Path,
                                                                     tmp_path: Path) -> None:
    process = subprocess.Popen([MANIPIPE, "run", _spec(repo), *SMALL, "--out", str(tmp_path)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=repo, env=ENV)
    assert process.stdout is not None
    run_dir = _run_dir(process.stdout.readline())
    log = run_dir / "metrics.jsonl"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not (log.exists() and '"phase": "train"' in log.read_text()):
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=300)
    assert process.returncode == 130, err
    assert "SIGINT: stopping at the end of this episode to write a checkpoint" in err
    assert f"--resume {run_dir}" in err and "continue with: manipipe run" in err and "Traceback" not in err
    stopped_at = torch.load(run_dir / "checkpoints" / "training.ckpt", weights_only=True)["trainer"]["transitions"]
    assert f"checkpoint written after {stopped_at} training transitions" in err
    assert 0 < stopped_at < 14
    resumed = _run(repo, "--resume", str(run_dir))
    assert resumed.returncode == 0, resumed.stderr
    assert f"resuming dqn at transition {stopped_at}" in resumed.stderr
    assert _transitions(run_dir) == _transitions(runs["straight"])
