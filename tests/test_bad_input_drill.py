"""The bad-input drill: every wrong input found by trying manipipe as a new user, through the real CLI.

Each input gives exit code 2 and one line (no traceback) naming what is wrong, ``validate`` and
``run`` give the same line, and nothing is left behind: no run directory, nothing outside ``--out``.
A few run in a subprocess of the installed console script; the rest through the same ``main`` in
this process (the parser, the error handling and the exit codes are the script's).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

MANIPIPE = str(Path(sys.executable).with_name("manipipe"))

BASE = """\
name: {name}
seed: 1
simulator: {{plugin: mujoco}}
perception: {{plugin: proximity}}
representation: {{plugin: phase_tuple}}
policy: {{plugin: random}}
release: {{plugin: bin}}
planner: {{plugin: ik}}
task: {{plugin: conveyor_pick_place}}
evaluate: {{scenarios: 1, max_steps: 2, milestones: [2], figures: 0}}
"""

SPECS = {
    "no_simulator": BASE.format(name="drill").replace("simulator: {plugin: mujoco}\n", ""),
    "nothing_to_run": BASE.format(name="drill").replace("evaluate: {scenarios: 1, max_steps: 2, milestones: [2], "
                                                        "figures: 0}\n", ""),
    "no_planner": BASE.format(name="drill").replace("planner: {plugin: ik}\n", ""),
    "duplicate_axis_value": BASE.format(name="drill") + "ablate:\n  axes:\n    - {path: policy.plugin, values: "
                                                        "[random, random]}\n",
    "duplicate_seed": BASE.format(name="drill") + "ablate:\n  axes:\n    - {path: policy.plugin, values: "
                                                  "[random]}\n  seeds: [1, 1]\n",
    "bool_count": BASE.format(name="drill").replace("max_steps: 2", "max_steps: true"),
    "milestone_beyond": BASE.format(name="drill").replace("milestones: [2]", "milestones: [5]"),
    "ablate_bad_value": BASE.format(name="drill") + "ablate:\n  axes:\n    - {path: policy.plugin, values: [rndom]}\n",
    "unknown_block": BASE.format(name="drill") + "plugins: {block: [frobnicate]}\n",
}

DRILL = [  # (spec key or None for BASE, extra arguments, a part of the one line)
    ("no_simulator", (), "spec.yaml:1:1: simulator: the spec has no 'simulator' section; `manipipe run` needs one "
                         "(simulators: mujoco, pybullet)"),
    ("nothing_to_run", (), "spec.yaml:1:1: the spec has neither a 'train' nor an 'evaluate' section"),
    (None, ("-o", "policy=null"), "<override -o #1>:1:8: policy: the spec has no 'policy' section"),
    (None, ("-o", "release=null"), "release: the spec has no 'release' section"),
    ("no_planner", (), "spec.yaml:8:16: planner: task 'conveyor_pick_place' needs a planner section"),
    (None, ("-o", "perception={plugin: threshold}"), "perception.plugin: perception 'threshold' gives mask, path; task "
                                                     "'conveyor_pick_place' needs features:passage; perception plugins "
                                                     "that fit: proximity"),
    (None, ("-o", "evaluate.max_steps=99999999999999999999"), "evaluate.max_steps: Input should be less than or equal "
                                                              "to 10000"),
    (None, ("-o", "evaluate.scenarios=1e23"), "evaluate.scenarios: 1e+23 is far too large here: at most 100000"),
    (None, ("-o", "policy={plugin: q_learning, params: {alpha: true}}"),
     "policy.params.alpha: expects a number, got a boolean (true)"),
    (None, ("-o", "task.params.lift_height=false"), "task.params.lift_height: expects a number, got a boolean (false)"),
    (None, ("-o", 'evaluate.scenarios="3"'), "evaluate.scenarios: expects an integer, got a string ('3')"),
    ("duplicate_axis_value", (), "spec.yaml:13:46: ablate.axes[0].values[1]: 'random' repeats values[0]"),
    ("duplicate_seed", (), "spec.yaml:14:14: ablate.seeds[1]: 1 repeats seeds[0]"),
    (None, ("-o", "simulator=mujoco"), "simulator: expected a component block {plugin: NAME, params: {...}}, got a "
                                       "string ('mujoco'); simulators: mujoco, pybullet"),
    (None, ("-o", "planner.plugin=Ik"), "planner.plugin: no planner named 'Ik'; did you mean 'ik'?"),
    ("bool_count", (), "expects an integer, got a boolean"),
    ("milestone_beyond", (), "from 1 to max_steps (2)"),
    ("ablate_bad_value", (), "ablate.axes[0].values[0]"),
    ("unknown_block", (), "plugins.block[0]: 'frobnicate' names no installed plugin"),
    (None, ("-o", "foo.bar=1"), "<override -o #1>:1:"),
    (None, ("-o", "evaluate.max_steps=true"), "expects an integer, got a boolean"),
]


def _write(tmp_path: Path, key: str | None) -> Path:
    path = tmp_path / "spec.yaml"
    path.write_text(SPECS[key] if key is not None else BASE.format(name="drill"))
    return path


@pytest.mark.parametrize(("key", "extra", "expected"), DRILL, ids=[f"{k or 'base'}{'+' if e else ''}{'_'.join(e)}"
                                                                  for k, e, _ in DRILL])
def test_validate_and_run_refuse_alike_and_leave_nothing(cli, tmp_path, monkeypatch, key, extra, expected):
    monkeypatch.chdir(tmp_path)
    spec = _write(tmp_path, key)
    answers = []
    for command in (("validate", str(spec), *extra), ("run", str(spec), *extra, "--out", str(tmp_path / "out"))):
        code, _, err = cli(*command)
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and "Traceback" not in err, (command, err)
        assert expected in lines[0], lines[0]
        answers.append(lines[0].removeprefix("manipipe: error: "))
    assert answers[0] == answers[1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.yaml"], "nothing is left behind"


BAD_NAMES = ["../../escape", "/abs/path", "a/b", "..", "x..y", ".hidden", "a b", "tab\\there", "nul\\0byte",
             "_lead", "a" * 101, "x" * 5000, "back\\\\slash"]
"""Names that once made a run directory outside ``--out`` (or could not name one), as YAML strings."""


@pytest.mark.parametrize("name", BAD_NAMES, ids=range(len(BAD_NAMES)))
def test_a_name_that_is_no_directory_name_is_refused(cli, problem_line, tmp_path, monkeypatch, name):
    import re

    monkeypatch.chdir(tmp_path)
    spec = tmp_path / "spec.yaml"
    spec.write_text(BASE.format(name=f'"{name}"'))
    for command in (("validate", str(spec)), ("run", str(spec), "--out", str(tmp_path / "out"))):
        code, out, err = cli(*command)
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and "Traceback" not in err, (command, out, err)
        match = re.match(problem_line, lines[0])
        assert match and match["field"] == "name" and match["line"] == "1", lines[0]
        assert "cannot name a run directory" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.yaml"], "nothing may be made"
    assert not (tmp_path.parent / "escape").exists() and not Path("/abs/path").exists()


@pytest.mark.parametrize("name", ["dlo_reshape_mujoco", "run-2.v1", "café", "A1"])
def test_plain_names_validate(cli, tmp_path, name):
    spec = tmp_path / "spec.yaml"
    spec.write_text(BASE.format(name=f'"{name}"'))
    code, out, err = cli("validate", str(spec))
    assert code == 0, err
    assert f"ok ({name}:" in out


def test_an_override_name_is_checked_too(cli, tmp_path):
    spec = _write(tmp_path, None)
    code, _, err = cli("validate", str(spec), "-o", "name=../up")
    assert code == 2 and err.startswith("<override -o #1>:1:6: name: '../up' cannot name a run directory"), err


@pytest.mark.parametrize(("args", "expected"), [
    (("-p", "mujoco", "plugins"), "-p only leaves a plugin out, written -p no:NAME"),
    (("-p", "no:frobnicate", "plugins"), "'frobnicate' names no installed plugin or component"),
    (("-p", "no:policy:frobnicate", "plugins"), "no policy named 'frobnicate' to leave out; policy components: "),
    (("schema", "--output", "/tmp"), "cannot write the schema there"),
])
def test_options_in_a_subprocess(args, expected):
    done = subprocess.run([MANIPIPE, *args], capture_output=True, text=True, timeout=120, check=False)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and expected in lines[0], done.stderr


@pytest.mark.parametrize("out", ["/proc", "a_file", "a_file/below"])
def test_an_out_that_cannot_hold_a_run_directory(tmp_path, monkeypatch, out):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a_file").write_text("")
    spec = _write(tmp_path, None)
    done = subprocess.run([MANIPIPE, "run", str(spec), "--out", out], capture_output=True, text=True, timeout=120,
                          check=False)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and "cannot make the run directory" in lines[0], done.stderr


def test_out_with_resume(cli, tmp_path):
    spec = _write(tmp_path, None)
    code, _, err = cli("run", str(spec), "--out", str(tmp_path / "o"), "--resume", str(tmp_path))
    assert code == 2 and err.strip() == "manipipe: error: --out and --resume: a resumed run stays in its own " \
                                        "directory; give one of them"


MANY = [  # (spec text, extra arguments, the fields of every line, in order)
    ("name: x\nseed: abc\n", (), ["simulator", "perception", "representation", "policy", "release", "task", None,
                                   "seed"]),
    ("name: ../x\n", (), ["simulator", "perception", "representation", "policy", "release", "task", None, "name"]),
    (BASE.format(name="drill").replace("figures: 0}", "figures: 0, baselines: [nope]}").replace("scenarios: 1",
                                                                                                 "scenarios: 0"),
     (), ["evaluate.scenarios", "evaluate.baselines[0]"]),
    (BASE.format(name="drill") + "plugins: {block: [frobnicate, 3]}\n", (), ["plugins.block[0]", "plugins.block[1]"]),
    (BASE.format(name="drill") + "ablate:\n  axes:\n    - {path: policy.plugin, values: [random, random]}\n"
     "    - {path: policy, values: [{plugin: random}]}\n  seeds: [1, 1, -3]\n", (),
     ["ablate.axes", "ablate.axes[0].values[1]", "ablate.seeds[1]", "ablate.seeds[2]"]),
]


@pytest.mark.parametrize(("text", "extra", "fields"), MANY, ids=range(len(MANY)))
def test_problems_that_do_not_depend_on_each_other_come_in_one_pass(cli, problem_line, tmp_path, monkeypatch, text,
                                                                    extra, fields):
    import re

    monkeypatch.chdir(tmp_path)
    spec = tmp_path / "spec.yaml"
    spec.write_text(text)
    answers = []
    for command in (("validate", str(spec), *extra), ("run", str(spec), *extra, "--out", str(tmp_path / "out"))):
        code, _, err = cli(*command)
        lines = [line.removeprefix("manipipe: error: ") for line in err.strip().splitlines()]
        matches = [re.match(problem_line, line) for line in lines]
        assert code == 2 and all(matches) and "Traceback" not in err, (command, err)
        assert [m["field"] for m in matches if m] == fields, err
        answers.append(lines)
    assert answers[0] == answers[1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.yaml"], "nothing is left behind"


@pytest.mark.parametrize("command", ["validate", "run"])
def test_a_spec_that_is_no_regular_file_is_refused_without_waiting(tmp_path, command):
    import os

    fifo = tmp_path / "f.yaml"
    os.mkfifo(fifo)
    for spec, kind in ((fifo, "a FIFO (named pipe)"), (Path("/dev/zero"), "a character device")):
        done = subprocess.run([MANIPIPE, command, str(spec), *(["--out", str(tmp_path / "out")] if command == "run"
                                                               else [])],
                              capture_output=True, text=True, timeout=120, check=False, cwd=tmp_path)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(lines) == 1, done.stderr
        assert lines[0].removeprefix("manipipe: error: ") == f"{spec}:1:1: cannot read spec: it is {kind}, not a " \
                                                              "regular file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.yaml"]
