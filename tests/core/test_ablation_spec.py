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
    - {path: policy.params.gamma, values: [0.5, 0.7, 0.9]}
    - {path: policy.params.alpha, values: [0.1, 0.5, 0.9], labels: [slow, mid, fast]}
  exclude:
    - {policy.params.alpha: mid}
""")
    result = plan(path)
    assert [cell.name for cell in result.cells] == ["policy.params.gamma=0.5, policy.params.alpha=slow",
                                                    "policy.params.gamma=0.9, policy.params.alpha=fast"]
    assert [cell.index for cell in result.cells] == [0, 1]
    assert result.seeds == [3], "no seeds: the spec's own"


def test_a_whole_block_is_one_value_and_blocks_of_one_plugin_are_told_apart_by_their_params(tmp_path):
    path = write(tmp_path, """\
ablate:
  axes:
    - path: planner
      values:
        - {plugin: ik}
        - {plugin: ompl, params: {planner: RRTConnect, time_limit: 0.5}}
        - {plugin: ompl, params: {planner: PRM, time_limit: 0.5}}
        - {plugin: ompl}
""")
    result = plan(path)
    assert [cell.labels["planner"] for cell in result.cells] == [
        "ik", "ompl (planner: RRTConnect, time_limit: 0.5)", "ompl (planner: PRM, time_limit: 0.5)", "ompl"]
    assert len({cell.slug for cell in result.cells}) == 4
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
    [line] = problems(path)  # the bad alpha of both policy cells: one line naming both
    match = re.match(problem_line, line)
    assert match, line
    assert (match["line"], match["col"]) == ("23", "21")
    assert match["field"] == "ablate.axes[1].values[1]"
    assert match["message"].endswith("(as policy.params.alpha of the 2 cells with policy.params.alpha=-2.0)")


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
    ("ablate:\n  axes:\n    - {path: policy.plugin, values: [sarsa]}\n  seeds: [1, 1]\n", "ablate.seeds"),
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


def test_a_problem_shared_by_many_cells_is_one_line(tmp_path, problem_line):
    path = write(tmp_path, """\
ablate:
  axes:
    - {path: policy.plugin, values: [q_learning, sarsa]}
    - {path: policy.params.gamma, values: [0.5, 0.9]}
    - {path: policy.params.alpha, values: [0.5, -2.0]}
""")
    [line] = problems(path)
    match = re.match(problem_line, line)
    assert match and match["field"] == "ablate.axes[2].values[1]", line
    assert "(as policy.params.alpha of the 4 cells with policy.params.alpha=-2.0)" in line


def test_a_base_problem_of_some_cells_names_them_once(tmp_path):
    path = write(tmp_path, """\
ablate:
  axes:
    - {path: policy.plugin, values: [q_learning, random]}
    - {path: policy.params.gamma, values: [0.5, 0.9]}
""")
    found = problems(path)
    assert [line for line in found if ":11:12: policy.params.alpha:" in line] == [
        f"{path}:11:12: policy.params.alpha: unknown key 'alpha' valid keys: (none) "
        "(in the 2 cells with policy.plugin=random)"], found


def test_a_bad_axis_path_is_located_at_the_path_and_hides_no_other_axis(tmp_path, problem_line):
    path = write(tmp_path, """\
ablate:
  axes:
    - {path: nosuchsection.x, values: [1, 2]}
    - {path: policy.params.foo.bar, values: [1]}
    - {path: policy.params.alpha.x, values: [1]}
    - {path: primitives.3.params.x, values: [1]}
    - {path: policy.params.gamma, values: [0.5, 3]}
""")
    found = problems(path)
    fields = [re.match(problem_line, line)["field"] for line in found]  # type: ignore[index]
    assert fields == ["ablate.axes[0].path", "ablate.axes[1].path", "ablate.axes[2].path", "ablate.axes[3].path",
                      "ablate.axes[4].values[1]"], found
    assert [line.split(": ")[0] for line in found[:4]] == [f"{path}:{n}:14" for n in (21, 22, 23, 24)]
    assert "nosuchsection: unknown key 'nosuchsection'" in found[0] and "(in" not in found[0]
    assert "policy.params.foo: unknown key 'foo'" in found[1]
    assert "policy.params.alpha is a float" in found[2]
    assert "primitives: " in found[3]
    assert "less than or equal to 1" in found[4]


def test_values_from_an_override_are_located_at_the_override(cli, problem_line, tmp_path):
    path = write(tmp_path, "ablate:\n  axes:\n    - {path: policy.plugin, values: [q_learning, sarsa]}\n")
    for command in ("ablate", "validate"):
        args = [command, str(path), "-o", "ablate.axes.0.values=[random, frob]"]
        code, out, err = cli(*args, *(["--out", str(tmp_path / "out")] if command == "ablate" else []))
        assert code == 2, (out, err)
        lines = err.strip().splitlines()
        frob = [line for line in lines if "'frob'" in line]
        assert len(frob) == 1 and frob[0].startswith("<override -o #1>:1:22: ablate.axes[0].values[1]: "), lines
        assert re.match(problem_line, frob[0])
        assert all(not line.startswith(f"{path}:2") for line in lines), lines
    assert not (tmp_path / "out").exists()
