"""A spec's name names run directories: one that is not a plain directory name is refused at validation.

``name: ../../escape`` and ``name: /abs/path`` once made the run directory outside ``--out``.
"""

from __future__ import annotations

import re

import pytest

SPEC = """\
name: {name}
simulator: {{plugin: mujoco}}
perception: {{plugin: proximity}}
representation: {{plugin: phase_tuple}}
policy: {{plugin: random}}
release: {{plugin: bin}}
planner: {{plugin: ik}}
task: {{plugin: conveyor_pick_place}}
evaluate: {{scenarios: 1, max_steps: 2, milestones: [2], figures: 0}}
"""

BAD = ["../../escape", "/abs/path", "a/b", "..", "x..y", ".hidden", "a b", "tab\\there", "nul\\0byte", "_lead",
       "a" * 101, "back\\\\slash"]


@pytest.mark.parametrize("name", BAD)
def test_a_name_that_is_no_directory_name_is_refused(cli, problem_line, tmp_path, name):
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC.format(name=f'"{name}"'))
    for command in (("validate", str(spec)), ("run", str(spec), "--out", str(tmp_path / "out"))):
        code, out, err = cli(*command)
        assert code == 2, (command, out, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in err, err
        match = re.match(problem_line, lines[0])
        assert match and match["field"] == "name" and match["line"] == "1", lines[0]
        assert "cannot name a run directory" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.yaml"], "nothing may be made"


@pytest.mark.parametrize("name", ["dlo_reshape_mujoco", "run-2.v1", "café", "A1"])
def test_plain_names_validate(cli, tmp_path, name):
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC.format(name=f'"{name}"'))
    code, out, err = cli("validate", str(spec))
    assert code == 0, err
    assert f"ok ({name}:" in out


def test_an_override_name_is_checked_too(cli, problem_line, tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC.format(name="fine"))
    code, _, err = cli("validate", str(spec), "-o", "name=../up")
    assert code == 2 and err.startswith("<override -o #1>:1:6: name: '../up' cannot name a run directory"), err
