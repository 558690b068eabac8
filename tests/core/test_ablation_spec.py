"""The ``ablate:`` section: cells expanded (grid, zip, exclusions), every cell validated before anything runs.

A bad value in any cell is one line naming the file, line and column where the value is written,
exit code 2, and no ablation directory is made.
"""

from __future__ import annotations

import re

import pytest

BASE = """\
name: sweep
seed: 3
simulator:
  plugin: mujoco
perception:
  plugin: proximity
representation:
  plugin: phase_tuple
policy:
  plugin: q_learning
  params: {alpha: 0.5}
release:
  plugin: bin
planner:
  plugin: ik
task:
  plugin: conveyor_pick_place
evaluate: {scenarios: 2, max_steps: 2, milestones: [2]}
"""


def write(tmp_path, ablate: str):
    path = tmp_path / "sweep.yaml"
    path.write_text(BASE + ablate, encoding="utf-8")
    return path


def plan(path, **kwargs):
    from manipipe.core.ablation import plan_ablation

    return plan_ablation(path, **kwargs)


def problems(path):
    from manipipe.core.errors import SpecError

    with pytest.raises(SpecError) as caught:
        plan(path)
    return [str(p) for p in caught.value.problems]


def test_grid_crosses_every_axis_last_fastest(tmp_path):
    path = write(tmp_path, """\
ablate:
  axes:
    - {path: policy.plugin, values: [q_learning, sarsa]}
    - {path: policy.params.alpha, values: [0.1, 0.5, 0.9]}
  seeds: [1, 2]
""")
    result = plan(path)
    assert [cell.labels for cell in result.cells] == [
        {"policy.plugin": p, "policy.params.alpha": a} for p in ("q_learning", "sarsa") for a in ("0.1", "0.5", "0.9")]
    assert result.seeds == [1, 2]
    jobs = result.jobs(tmp_path / "out")
    assert len(jobs) == 12 and len({job.key for job in jobs}) == 12
    assert jobs[0].overrides[-3:] == ('policy.params.alpha=0.1', "ablate=null", "seed=1")
    assert result.main_policy == {0: "q_learning", 1: "q_learning", 2: "q_learning", 3: "sarsa", 4: "sarsa",
                                  5: "sarsa"}


def test_zip_pairs_values_and_exclusions_drop_cells(tmp_path):
    path = write(tmp_path, """\
ablate:
  mode: zip
  axes:
    - {path: policy.plugin, values: [q_learning, sarsa, q_learning]}
    - {path: policy.params.alpha, values: [0.1, 0.5, 0.9], labels: [slow, mid, fast]}
  exclude:
    - {policy.params.alpha: mid}
""")
    result = plan(path)
    assert [cell.name for cell in result.cells] == ["policy.plugin=q_learning, policy.params.alpha=slow",
                                                    "policy.plugin=q_learning, policy.params.alpha=fast"]
    assert [cell.index for cell in result.cells] == [0, 1]
    assert result.seeds == [3], "no seeds: the spec's own"


def test_a_whole_block_is_one_value(tmp_path):
    path = write(tmp_path, """\
ablate:
  axes:
    - path: planner
      values:
        - {plugin: ik}
        - {plugin: ompl, params: {planner: RRTConnect, time_limit: 0.5}}
""")
    result = plan(path)
    assert [cell.labels["planner"] for cell in result.cells] == ["ik", "ompl"]
    assert 'planner={"plugin": "ompl", "params": {"planner": "RRTConnect", "time_limit": 0.5}}' in \
        result.jobs(tmp_path)[1].overrides


def test_bad_value_in_a_cell_is_located_where_it_is_written(tmp_path, problem_line):
    path = write(tmp_path, """\
ablate:
  axes:
    - {path: policy.plugin, values: [q_learning, sarsa]}
    - path: policy.params.alpha
      values: [0.5, -2.0]
""")
    found = problems(path)
    assert len(found) == 2, found  # the bad alpha in both policy cells, each one line
    for line in found:
        match = re.match(problem_line, line)
        assert match, line
        assert (match["line"], match["col"]) == ("23", "21")
        assert match["field"] == "ablate.axes[1].values[1]"
        assert "policy.params.alpha" in match["message"]


def test_bad_field_inside_a_block_value_points_inside_it(tmp_path, problem_line):
    path = write(tmp_path, """\
ablate:
  axes:
    - path: planner
      values:
        - {plugin: ik}
        - plugin: ompl
          params: {planner: RRTConnect, time_limt: 0.5}
""")
    [line] = problems(path)
    match = re.match(problem_line, line)
    assert match and match["line"] == "25", line
    assert match["field"] == "ablate.axes[0].values[1].params.time_limt"


def test_unknown_plugin_in_an_axis_names_the_choices(tmp_path):
    path = write(tmp_path, "ablate:\n  axes:\n    - {path: policy.plugin, values: [q_learning, sarsaa]}\n")
    [line] = problems(path)
    assert "ablate.axes[0].values[1]" in line and "sarsa" in line and ":21:" in line


def test_a_params_mismatch_of_a_swapped_plugin_names_the_cell(tmp_path):
    path = write(tmp_path, "ablate:\n  axes:\n    - {path: policy.plugin, values: [q_learning, random]}\n")
    [line] = problems(path)
    assert "policy.params.alpha" in line and "(in cell policy.plugin=random)" in line


@pytest.mark.parametrize(("ablate", "expected"), [
    ("ablate:\n  axes:\n    - {path: seed, values: [1, 2]}\n", "cannot be ablated"),
    ("ablate:\n  axes:\n    - {path: policy, values: [{plugin: sarsa}]}\n"
     "    - {path: policy.params.alpha, values: [1]}\n",
     "both set"),
    ("ablate:\n  mode: zip\n  axes:\n    - {path: policy.plugin, values: [sarsa]}\n"
     "    - {path: policy.params.alpha, values: [0.1, 0.2]}\n", "one length"),
    ("ablate:\n  axes:\n    - {path: policy.plugin, values: []}\n", "at least 1"),
    ("ablate:\n  axes:\n    - {path: policy..plugin, values: [sarsa]}\n", "pattern"),
    ("ablate:\n  axes:\n    - {path: policy.plugin, values: [sarsa]}\n  exclude:\n    - {policy.plugn: sarsa}\n",
     "is not an axis"),
    ("ablate:\n  axes:\n    - {path: policy.plugin, values: [sarsa]}\n  exclude:\n    - {policy.plugin: dqn}\n",
     "is not a value of axis"),
    ("ablate:\n  axes:\n    - {path: policy.plugin, values: [sarsa]}\n  exclude:\n    - {policy.plugin: sarsa}\n",
     "every cell is excluded"),
    ("ablate:\n  axes:\n    - {path: policy.plugin, values: [sarsa]}\n  seeds: [1, 1]\n", "distinct"),
])
def test_bad_sweeps_are_one_line_each(cli, problem_line, tmp_path, ablate, expected):
    path = write(tmp_path, ablate)
    code, out, err = cli("ablate", str(path), "--out", str(tmp_path / "out"))
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert re.match(problem_line, lines[0]) and expected in lines[0], lines[0]
    assert not (tmp_path / "out").exists(), "nothing may start"


def test_validate_checks_every_cell(cli, tmp_path):
    good = write(tmp_path, "ablate:\n  axes:\n    - {path: policy.plugin, values: [q_learning, sarsa]}\n"
                           "  seeds: [1, 2, 3]\n")
    code, out, err = cli("validate", str(good))
    assert code == 0, err
    assert "ablate: 2 cells x 3 seeds" in out
    bad = write(tmp_path, "ablate:\n  axes:\n    - {path: policy.params.alpha, values: [0.5, 7]}\n")
    code, out, err = cli("validate", str(bad))
    assert code == 2 and "ablate.axes[0].values[1]" in err, err


def test_a_spec_without_ablate_is_refused_by_ablate(cli, tmp_path):
    path = tmp_path / "plain.yaml"
    path.write_text(BASE)
    code, _, err = cli("ablate", str(path))
    assert code == 2
    assert err.count("\n") == 1 and "no 'ablate' section" in err


def test_out_with_resume_is_refused(cli, tmp_path):
    path = write(tmp_path, "ablate:\n  axes:\n    - {path: policy.plugin, values: [sarsa]}\n")
    code, _, err = cli("ablate", str(path), "--out", "x", "--resume", str(tmp_path))
    assert code == 2 and "--out and --resume" in err


def test_resume_of_a_folder_that_is_no_ablation(cli, tmp_path):
    path = write(tmp_path, "ablate:\n  axes:\n    - {path: policy.plugin, values: [sarsa]}\n")
    code, _, err = cli("ablate", str(path), "--resume", str(tmp_path))
    assert code == 2 and "not an ablation directory" in err and err.count("\n") == 1


def test_zero_workers_is_refused(cli, tmp_path):
    path = write(tmp_path, "ablate:\n  axes:\n    - {path: policy.plugin, values: [sarsa]}\n")
    code, _, err = cli("ablate", str(path), "--workers", "0", "--out", str(tmp_path / "out"))
    assert code == 2 and "--workers must be at least 1" in err
