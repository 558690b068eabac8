"""``manipipe ablate`` end to end on ``examples/ablate_conveyor_smoke.yaml``: real MuJoCo conveyor runs.

The same sweep gives the same table on one local worker, two, and a local Ray with 2 CPUs; a worker
killed with SIGKILL mid-sweep is a failed run with its reason while the others finish, and
``--resume`` reruns only it, ending with the table of an uninterrupted sweep; a run that raises is
failed with its reason.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

MANIPIPE = str(Path(sys.executable).with_name("manipipe"))
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}

SMOKE = Path(__file__).resolve().parents[1] / "examples" / "ablate_conveyor_smoke.yaml"


def _ablate(spec: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([MANIPIPE, "ablate", str(spec), *args], capture_output=True, text=True, env=ENV,
                          timeout=900, check=False)


def _directory(stdout: str) -> Path:
    first = stdout.splitlines()[0]
    assert first.startswith("ablation directory: "), stdout
    return Path(first.removeprefix("ablation directory: ").removesuffix(" (resumed)"))


def _state(directory: Path) -> dict[str, object]:
    return json.loads((directory / "ablation.json").read_text())


@pytest.fixture(scope="module")
def spec(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ablation") / "sweep.yaml"
    path.write_text(SMOKE.read_text())
    return path


@pytest.fixture(scope="module")
def reference(spec: Path) -> Path:
    """The sweep on two local workers, uninterrupted (its stderr in ``two.err`` beside the spec)."""
    done = _ablate(spec, "--workers", "2", "--out", str(spec.parent / "two"))
    assert done.returncode == 0, done.stderr
    (spec.parent / "two.err").write_text(done.stderr)
    return _directory(done.stdout)


def _alive(pid: int) -> bool:
    """Whether process ``pid`` still runs (a zombie waiting for its reaper does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")


def test_the_sweep_writes_its_tables_and_runs(reference: Path) -> None:
    state = _state(reference)
    runs = state["runs"]
    assert isinstance(runs, list) and [r["key"] for r in runs] == [
        "00-q_learning-seed1", "00-q_learning-seed2", "01-sarsa-seed1", "01-sarsa-seed2"]
    assert all(r["status"] == "ok" for r in runs)
    for run in runs:
        summary = json.loads((reference / run["run_dir"] / "summary.json").read_text())
        assert summary["seed"] == run["seed"]
        spec = (reference / run["run_dir"] / "spec.yaml").read_text()
        assert f"plugin: {run['labels']['policy.plugin']}" in spec and "ablate: null" in spec
        assert run["metrics"]["held_out.policy.success_within_2"] == summary["evaluate"][
            run["labels"]["policy.plugin"]]["success_within"]["2"]
    rows = (reference / "ablation.csv").read_text().splitlines()
    assert len(rows) == 5 and rows[0].startswith("cell,policy.plugin,seed,status,reason,run_dir,")
    header = rows[0].split(",")
    for column in ("held_out.policy.step_mean_placed", "held_out.policy.step_mean_clock",
                   "held_out.random.step_mean_picked", "held_out.policy.failures_grasp_failed",
                   "held_out.policy.mean_final_outcome"):
        assert column in header, header
    assert not [c for c in header if c.endswith("time") or "wall" in c], "nothing wall-clock timed"
    report = (reference / "report.md").read_text()
    assert "### held_out: success_within_2" in report and "| 1 | sarsa |" in report
    tables = re.findall(r"^### (\S+): (\S+)$", report, flags=re.M)
    assert len(tables) > 10
    for protocol, metric in tables:
        chart = reference / "figures" / f"{protocol}_{metric}.png"
        assert f"](figures/{chart.name})" in report and chart.stat().st_size > 1000
    assert (reference / "figures" / "success_curves.png").is_file()
    void = report.split("### held_out: void_grasps\n", 1)[1].split("###", 1)[0]
    assert "| **" not in void, "every cell ties: none is marked best"
    err = (reference.parents[1] / "two.err").read_text()
    for cell, name in enumerate(("q_learning", "sarsa")):
        assert len(re.findall(rf"^cell {cell} \(policy.plugin={name}\): done: held_out success_within_2 "
                              r"\d+% \[\d+%, \d+%\] over 2 seeds$", err, flags=re.M)) == 1, err
    assert len(re.findall(r"^\[\d/4\] policy.plugin=", err, flags=re.M)) == 4, "a line per finished run too"


def test_one_worker_gives_the_same_table(spec: Path, reference: Path) -> None:
    done = _ablate(spec, "--workers", "1", "--out", str(spec.parent / "one"))
    assert done.returncode == 0, done.stderr
    directory = _directory(done.stdout)
    assert (directory / "ablation.csv").read_text() == (reference / "ablation.csv").read_text()
    assert (directory / "report.md").read_text().replace(str(directory), "") == \
        (reference / "report.md").read_text().replace(str(reference), "")


def test_ray_gives_the_same_table(spec: Path, reference: Path) -> None:
    pytest.importorskip("ray", reason="the ray extra (pip install 'manipipe[ray]'); `make test` installs it")
    done = _ablate(spec, "--executor", "ray", "--workers", "2", "--out", str(spec.parent / "ray"))
    assert done.returncode == 0, done.stderr
    directory = _directory(done.stdout)
    assert "4 to run on 2 ray workers" in done.stdout
    assert (directory / "ablation.csv").read_text() == (reference / "ablation.csv").read_text()


def test_a_killed_worker_fails_its_run_only_and_resume_reruns_it(spec: Path, reference: Path) -> None:
    process = subprocess.Popen([MANIPIPE, "ablate", str(spec), "--workers", "2", "--out", str(spec.parent / "kill")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    assert process.stdout is not None
    directory = _directory(process.stdout.readline())
    victim = "00-q_learning-seed2"
    pid_file = directory / "logs" / f"{victim}.pid"
    deadline = time.monotonic() + 300
    while not (directory / "runs" / victim / "spec.yaml").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(int(pid_file.read_text()), signal.SIGKILL)
    _, err = process.communicate(timeout=600)
    assert process.returncode == 1, err
    assert f"--resume {directory}" in err
    runs = {r["key"]: r for r in _state(directory)["runs"]}  # type: ignore[union-attr]
    assert runs[victim]["status"] == "failed" and runs[victim]["reason"] == "worker process killed by SIGKILL"
    assert all(r["status"] == "ok" for key, r in runs.items() if key != victim)
    assert "| policy.plugin=q_learning | 2 | worker process killed by SIGKILL |" in \
        (directory / "report.md").read_text()
    kept = {key: (directory / "runs" / key / "summary.json").stat().st_mtime_ns for key in runs if key != victim}

    resumed = _ablate(spec, "--resume", str(directory))
    assert resumed.returncode == 0, resumed.stderr
    assert "4 runs; 1 to run" in resumed.stdout
    assert kept == {key: (directory / "runs" / key / "summary.json").stat().st_mtime_ns for key in kept}
    assert (directory / "ablation.csv").read_text() == (reference / "ablation.csv").read_text()


def test_a_run_that_raises_is_failed_with_its_reason(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from manipipe.core.ablation import plan_ablation, run_ablation

    spec = tmp_path / "one.yaml"
    spec.write_text(SMOKE.read_text())
    plan = plan_ablation(spec, overrides=["ablate.axes.0.values=[sarsa]", "ablate.seeds=[1]"])
    spec.unlink()  # the spec is gone by the time the worker reads it
    assert run_ablation(plan, out=tmp_path / "out", workers=1).code == 1
    directory = _directory(capsys.readouterr().out)
    [run] = _state(directory)["runs"]  # type: ignore[misc]
    assert run["status"] == "failed" and run["reason"].startswith("SpecError: ") and "cannot read spec" in \
        run["reason"]
    assert "## Failed runs" in (directory / "report.md").read_text()


def test_ctrl_c_keeps_the_finished_runs_and_reports_them(spec: Path, reference: Path) -> None:
    process = subprocess.Popen([MANIPIPE, "ablate", str(spec), "--workers", "1", "--out", str(spec.parent / "int")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    assert process.stdout is not None
    directory = _directory(process.stdout.readline())
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not (
            (directory / "ablation.json").exists()
            and any(r["status"] == "ok" for r in _state(directory)["runs"])):  # type: ignore[union-attr]
        time.sleep(0.1)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert f"--resume {directory}" in err and "Traceback" not in err
    report = (directory / "report.md").read_text()
    assert "## Not run yet" in report and "| 0 | q_learning | " in report
    resumed = _ablate(spec, "--resume", str(directory))
    assert resumed.returncode == 0, resumed.stderr
    assert (directory / "ablation.csv").read_text() == (reference / "ablation.csv").read_text()


def _descendants(pid: int) -> list[int]:
    """Every process under ``pid``."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").glob("[0-9]*/stat"):
        try:
            children.setdefault(int(entry.read_text().rsplit(")", 1)[1].split()[1]), []).append(int(entry.parent.name))
        except (OSError, IndexError, ValueError):
            continue
    found, todo = [], list(children.get(pid, []))
    while todo:
        found.append(todo.pop())
        todo.extend(children.get(found[-1], []))
    return found


@pytest.mark.parametrize("executor", ["local", "ray"])
def test_a_killed_sweep_takes_its_workers_with_it(spec: Path, executor: str) -> None:
    if executor == "ray":
        pytest.importorskip("ray", reason="the ray extra (pip install 'manipipe[ray]'); `make test` installs it")
    process = subprocess.Popen([MANIPIPE, "ablate", str(spec), "--workers", "2", "--executor", executor,
                                "--out", str(spec.parent / f"orphans-{executor}")],
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=ENV)
    assert process.stdout is not None
    directory = _directory(process.stdout.readline())
    keys = ["00-q_learning-seed1", "00-q_learning-seed2"]
    deadline = time.monotonic() + 300
    while not all((directory / "runs" / key / "spec.yaml").exists() for key in keys) and time.monotonic() < deadline:
        time.sleep(0.05)
    workers = [int((directory / "logs" / f"{key}.pid").read_text()) for key in keys]
    started = _descendants(process.pid)  # the workers; Ray's own processes too (a local Ray is ours)
    assert all(_alive(pid) for pid in workers) and set(workers) <= set(started)
    process.kill()
    process.wait(timeout=60)
    deadline = time.monotonic() + 10
    while any(_alive(pid) for pid in started) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [pid for pid in started if _alive(pid)], "the processes of a SIGKILLed sweep must end with it"


@pytest.mark.parametrize("address", ["auto", "127.0.0.1:1"])
def test_a_ray_address_without_a_cluster_is_one_line(spec: Path, tmp_path: Path, address: str) -> None:
    pytest.importorskip("ray", reason="the ray extra (pip install 'manipipe[ray]'); `make test` installs it")
    env = {key: value for key, value in ENV.items() if key != "RAY_ADDRESS"}
    env["RAY_TMPDIR"] = str(tmp_path / "ray")  # no `ray start` recorded a cluster there
    done = subprocess.run([MANIPIPE, "ablate", str(spec), "--executor", "ray", "--address", address,
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, env=env, timeout=120,
                          check=False)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"manipipe: error: --address {address}: "), done.stderr
    assert "no running Ray cluster" in lines[0] if address == "auto" else "no Ray cluster answers" in lines[0]
    assert not (tmp_path / "out").exists()


DQN_SPEC = Path(__file__).resolve().parents[1] / "examples" / "dlo_reshape_dqn.yaml"
LONG_EPISODE = [  # a small DQN run whose one training episode outlasts the grace a cancelled run gets
    "-o", "task.params.scene.rope.segments=10", "-o", "task.params.scene.camera.width=128",
    "-o", "task.params.scene.camera.height=80", "-o", "train.demonstrations=0", "-o", "train.autonomous=400",
    "-o", "train.change_target_every=400", "-o", "train.checkpoint_every=400", "-o", "train.threshold_start=1.0",
    "-o", "train.threshold_end=1.0", "-o", "train.threshold_step=0.0", "-o", "policy.params.channels=8",
    "-o", "policy.params.batch_size=8", "-o", "policy.params.learn_starts=4", "-o", "evaluate.scenarios=1",
    "-o", "evaluate.max_steps=2", "-o", "evaluate.milestones=[2]", "-o", "evaluate.figures=0",
    "-o", "ablate={axes: [{path: policy.params.double_dqn, values: [true]}], seeds: [1]}",
]


def test_ctrl_c_during_a_learners_run_leaves_nothing_behind(tmp_path: Path) -> None:
    process = subprocess.Popen([MANIPIPE, "ablate", str(DQN_SPEC), *LONG_EPISODE, "--workers", "1",
                                "--out", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=ENV)
    assert process.stdout is not None
    directory = _directory(process.stdout.readline())
    [log] = [directory / "logs" / "00-true-seed1.log"]
    deadline = time.monotonic() + 300
    while "train dqn:" not in (log.read_text() if log.exists() else "") and time.monotonic() < deadline:
        time.sleep(0.2)
    assert process.poll() is None, "the run must still be training"
    worker = int(log.with_suffix(".pid").read_text())
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert f"--resume {directory}" in err and "Traceback" not in err
    assert "leaked" not in err and "resource_tracker" not in err, err
    assert not _alive(worker)
