"""Target files and images a spec names are checked by ``validate`` as ``run`` would, from the spec's folder."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

SPEC = """\
name: targets
simulator: {{plugin: mujoco}}
perception: {{plugin: threshold}}
representation: {{plugin: grid_path}}
policy: {{plugin: random}}
release: {{plugin: projection}}
task:
  plugin: rope_reshape
  params:
    library_size: 1
    {key}: [{value}]
evaluate: {{scenarios: 1, max_steps: 2}}
"""


def _spec(tmp_path, key: str, value: str):
    folder = tmp_path / "specs"
    (folder / "targets").mkdir(parents=True, exist_ok=True)
    line = [[0.0, -0.25 + 0.05 * i] for i in range(11)]  # 0.5 m, the default rope's length, on the table top
    (folder / "targets" / "line.json").write_text(json.dumps({"points": line}))
    (folder / "targets" / "short.json").write_text(json.dumps([[0.0, 0.0], [0.1, 0.0]]))
    cv2.imwrite(str(folder / "targets" / "small.png"), np.zeros((20, 32, 3), np.uint8))
    spec = folder / "spec.yaml"
    spec.write_text(SPEC.format(key=key, value=value))
    return spec


def test_a_relative_target_file_starts_from_the_spec_folder(cli, tmp_path, monkeypatch):
    spec = _spec(tmp_path, "target_files", "targets/line.json")
    monkeypatch.chdir(tmp_path)  # not the spec's folder
    code, _, err = cli("validate", str(spec))
    assert code == 0, err
    from manipipe.core.spec import load_spec

    [resolved] = load_spec(spec).configs["task"].target_files
    assert resolved == str(spec.parent.resolve() / "targets" / "line.json")


@pytest.mark.parametrize(("key", "value", "expected"), [
    ("target_files", "targets/missing.json", "file not found"),
    ("target_files", "targets/short.json", "differs from cable_length 0.5 m"),
    ("target_files", "/dev/zero", "unknown extension"),
    ("target_images", "targets/missing.png", "no such target image"),
    ("target_images", "targets/small.png", "target image is 32x20 but the camera is 960x600"),
    ("target_images", "/dev/zero", "no such target image"),
])
def test_a_bad_target_is_one_line_from_validate_and_run_alike(cli, problem_line, tmp_path, key, value, expected):
    import re

    spec = _spec(tmp_path, key, value)
    answers = []
    for command in (("validate", str(spec)), ("run", str(spec), "--out", str(tmp_path / "out"))):
        code, _, err = cli(*command)
        assert code == 2, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and expected in lines[0], lines
        match = re.match(problem_line, lines[0])
        assert match and match["field"] == f"task.params.{key}[0]" and match["line"] == "11", lines[0]
        answers.append(lines[0])
    assert answers[0] == answers[1]
    assert not (tmp_path / "out").exists(), "a run refused on bad input leaves no directory"
