"""Each class of bad spec input gives one line FILE:LINE:COL: field: message, exit code 2, no traceback.

:data:`GOOD` is a whole runnable spec, so that each test's bad input is its only problem.
"""

from __future__ import annotations

import re
import time

import pytest

GOOD = """\
name: demo
seed: 1
perception:
  plugin: threshold
  params:
    method: otsu
representation:
  plugin: grid_path
policy:
  plugin: q_learning
  params:
    alpha: 0.2
release: {plugin: projection}
simulator: {plugin: mujoco}
task:
  plugin: rope_reshape
train:
  demonstrations: 10
  autonomous: 10
"""


def write(tmp_path, text: str | bytes, name: str = "spec.yaml"):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def one_problem(cli, problem_line, *args):
    code, out, err = cli("validate", *args)
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    match = re.match(problem_line, lines[0])
    assert match, lines[0]
    return match


def test_good_spec_validates(cli, tmp_path):
    code, out, err = cli("validate", str(write(tmp_path, GOOD)))
    assert code == 0, err
    assert "ok" in out


def test_a_spec_run_cannot_run_is_refused_by_validate_too(cli, problem_line, tmp_path):
    no_simulator = write(tmp_path, GOOD.replace("simulator: {plugin: mujoco}\n", ""), "partial.yaml")
    nothing = write(tmp_path, GOOD.replace("train:\n  demonstrations: 10\n  autonomous: 10\n", ""), "idle.yaml")
    for spec, field, expected in ((no_simulator, "simulator", "the spec has no 'simulator' section; `manipipe run` "
                                   "needs one (simulators: mujoco, pybullet)"),
                                  (nothing, None, "the spec has neither a 'train' nor an 'evaluate' section")):
        answers = []
        for command in ("validate", "run"):
            code, _, err = cli(command, str(spec), *(["--out", str(tmp_path / "out")] if command == "run" else []))
            assert code == 2 and expected in err and err.count("\n") == 1, (command, err)
            answers.append(err.removeprefix("manipipe: error: "))
        assert answers[0] == answers[1]
        match = re.match(problem_line, answers[0].strip())
        assert match and match["file"] == str(spec) and match["line"] == "1" and match["field"] == field, answers[0]
    assert not (tmp_path / "out").exists()


def test_a_spec_with_only_a_name_names_every_missing_section_at_once(cli, problem_line, tmp_path):
    spec = write(tmp_path, "name: lonely\n", "lonely.yaml")
    for command in ("validate", "run"):
        code, _, err = cli(command, str(spec), *(["--out", str(tmp_path / "out")] if command == "run" else []))
        lines = [line.removeprefix("manipipe: error: ") for line in err.strip().splitlines()]
        assert code == 2 and all(re.match(problem_line, line) for line in lines), err
        assert [re.match(problem_line, line)["field"] for line in lines] == [
            "simulator", "perception", "representation", "policy", "release", "task", None]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("section", ["simulator", "perception", "representation", "policy", "release", "task"])
def test_a_missing_pipeline_section_is_refused_by_validate(cli, problem_line, tmp_path, section):
    spec = write(tmp_path, GOOD)
    match = one_problem(cli, problem_line, str(spec), "-o", f"{section}=null")
    assert match["file"] == "<override -o #1>" and match["field"] == section
    assert f"the spec has no {section!r} section" in match["message"]


def test_a_task_that_plans_needs_a_planner(cli, problem_line, tmp_path):
    spec = write(tmp_path, GOOD)
    match = one_problem(cli, problem_line, str(spec), "-o", "task.params.scene.robot=arm")
    assert (match["field"], match["line"], match["col"]) == ("planner", "16", "11"), match.group(0)
    assert "task 'rope_reshape' needs a planner section (its params.scene.robot is arm" in match["message"]
    assert "planners: ik, ompl" in match["message"]
    code, _, err = cli("validate", str(spec), "-o", "task.params.scene.robot=arm", "-o", "planner.plugin=ik")
    assert code == 0, err


def test_a_perception_that_cannot_feed_the_task_is_refused(cli, problem_line, tmp_path):
    spec = write(tmp_path, GOOD)
    match = one_problem(cli, problem_line, str(spec), "-o", "perception={plugin: proximity}")
    assert match["field"] == "perception.plugin" and match["file"] == "<override -o #1>"
    assert match["message"] == ("perception 'proximity' gives features:passage; task 'rope_reshape' needs mask, path; "
                                "perception plugins that fit: ariadne, dlo_endpoints, dlo_segmentation, ground_truth, "
                                "threshold")


def test_yaml_syntax_error(cli, problem_line, tmp_path):
    path = write(tmp_path, "name: demo\npolicy:\n  plugin: [oracle\n")
    m = one_problem(cli, problem_line, str(path))
    assert m["file"] == str(path) and int(m["line"]) >= 3


def test_duplicate_key(cli, problem_line, tmp_path):
    path = write(tmp_path, GOOD.replace("seed: 1\n", "seed: 1\nseed: 2\n"))
    m = one_problem(cli, problem_line, str(path))
    assert (m["line"], m["field"]) == ("3", "seed")
    assert "duplicate key 'seed'" in m["message"] and "line 2" in m["message"]


def test_unknown_top_level_key_with_suggestion(cli, problem_line, tmp_path):
    path = write(tmp_path, GOOD + "evaluat:\n  scenarios: 3\n")
    m = one_problem(cli, problem_line, str(path))
    assert (m["line"], m["col"], m["field"]) == ("20", "1", "evaluat")
    assert "did you mean 'evaluate'?" in m["message"] and "valid keys:" in m["message"]


def test_unknown_plugin_param_with_valid_keys(cli, problem_line, tmp_path):
    path = write(tmp_path, GOOD.replace("    alpha: 0.2\n", "    alpha: 0.2\n    gama: 0.5\n"))
    m = one_problem(cli, problem_line, str(path))
    assert (m["line"], m["col"], m["field"]) == ("13", "5", "policy.params.gama")
    assert "did you mean 'gamma'?" in m["message"] and "epsilon" in m["message"]


def test_unknown_plugin_did_you_mean_and_choices(cli, problem_line, tmp_path):
    path = write(tmp_path, GOOD.replace("plugin: q_learning", "plugin: q_learnin"))
    m = one_problem(cli, problem_line, str(path))
    assert (m["line"], m["col"], m["field"]) == ("10", "11", "policy.plugin")
    assert "no policy named 'q_learnin'; did you mean 'q_learning'?" in m["message"]
    assert "known: " in m["message"] and "sarsa" in m["message"]


def test_wrong_type(cli, problem_line, tmp_path):
    path = write(tmp_path, GOOD.replace("alpha: 0.2", "alpha: fast"))
    m = one_problem(cli, problem_line, str(path))
    assert (m["line"], m["field"]) == ("12", "policy.params.alpha")
    assert "valid number" in m["message"] and "'fast'" in m["message"]


def test_out_of_range(cli, problem_line, tmp_path):
    path = write(tmp_path, GOOD.replace("demonstrations: 10", "demonstrations: -3"))
    m = one_problem(cli, problem_line, str(path))
    assert m["field"] == "train.demonstrations" and "greater than or equal to 0" in m["message"]


def test_literal_choices_are_named(cli, problem_line, tmp_path):
    path = write(tmp_path, GOOD.replace("method: otsu", "method: otsuu"))
    m = one_problem(cli, problem_line, str(path))
    assert m["field"] == "perception.params.method"
    assert "'otsu', 'color' or 'fixed'" in m["message"]


@pytest.mark.parametrize("nan", [".nan", ".NaN", ".inf"])
def test_nan_and_inf_refused(cli, problem_line, tmp_path, nan):
    path = write(tmp_path, GOOD.replace("alpha: 0.2", f"alpha: {nan}"))
    m = one_problem(cli, problem_line, str(path))
    assert m["field"] == "policy.params.alpha" and ("NaN" in m["message"] or "finite" in m["message"])


def test_missing_required_field(cli, problem_line, tmp_path):
    path = write(tmp_path, GOOD.replace("name: demo\n", ""))
    m = one_problem(cli, problem_line, str(path))
    assert m["field"] == "name" and "required" in m["message"]


def test_missing_file(cli, problem_line, tmp_path):
    m = one_problem(cli, problem_line, str(tmp_path / "nope.yaml"))
    assert "cannot read" in m["message"]


def test_unreadable_file(cli, problem_line, tmp_path):
    m = one_problem(cli, problem_line, str(tmp_path))  # a directory is not a readable spec
    assert "cannot read" in m["message"]


def test_non_utf8(cli, problem_line, tmp_path):
    path = write(tmp_path, GOOD.encode() + b"description: caf\xe9\n")
    m = one_problem(cli, problem_line, str(path))
    assert m["line"] == "20" and "UTF-8" in m["message"]


def test_python_tags_refused_and_never_run(cli, problem_line, tmp_path):
    marker = tmp_path / "pwned"
    path = write(tmp_path, f"name: !!python/object/apply:os.system ['touch {marker}']\n")
    m = one_problem(cli, problem_line, str(path))
    assert "not allowed" in m["message"]
    assert not marker.exists()


def test_alias_bomb_is_bounded(cli, problem_line, tmp_path):
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, 10):
        refs = ", ".join([f"*a{i - 1}"] * 9)
        lines.append(f"a{i}: &a{i} [{refs}]")
    path = write(tmp_path, "name: bomb\n" + "\n".join(lines) + "\n")
    start = time.perf_counter()
    m = one_problem(cli, problem_line, str(path))
    assert time.perf_counter() - start < 30  # bounded: the full expansion would be 9**10 nodes
    assert "alias" in m["message"] or "nodes" in m["message"]


def test_spec_that_is_not_a_mapping(cli, problem_line, tmp_path):
    m = one_problem(cli, problem_line, str(write(tmp_path, "- just\n- a list\n")))
    assert "mapping" in m["message"]


def test_unavailable_plugin_names_the_install(tmp_path):
    from pydantic import Field

    from manipipe.core.config import ComponentConfig
    from manipipe.core.errors import SpecError
    from manipipe.core.spec import resolve_spec
    from manipipe.core.yaml_loader import load_yaml_text
    from manipipe.registry import manager

    class NeedsEngine(ComponentConfig):
        steps: int = Field(1, ge=1)

    loaded = manager.get_plugins()
    loaded.registry.add("simulator", "needs_engine", factory="nowhere:Nothing", config=NeedsEngine,
                        requires=("definitely_not_installed_engine",), extra="mujoco")
    try:
        text = "name: x\nsimulator:\n  plugin: needs_engine\n"
        with pytest.raises(SpecError) as info:
            resolve_spec(load_yaml_text(text, file="s.yaml"))
        # with the sections `manipipe run` would still miss, in the same pass
        (problem,) = [p for p in info.value.problems if p.field == "simulator.plugin"]
        assert str(problem).startswith("s.yaml:3:11: simulator.plugin: simulator 'needs_engine' is unavailable")
        assert "pip install 'manipipe[mujoco]'" in str(problem)
    finally:
        loaded.registry._entries.pop(("simulator", "needs_engine"))


def test_every_problem_is_reported_sorted_by_line(cli, problem_line, tmp_path):
    text = GOOD.replace("alpha: 0.2", "alpha: 2").replace("method: otsu", "method: nope")
    code, _, err = cli("validate", str(write(tmp_path, text)))
    assert code == 2
    lines = err.strip().splitlines()
    assert [re.match(problem_line, line)["field"] for line in lines] == ["perception.params.method",
                                                                         "policy.params.alpha"]


class TestOverrides:
    def test_override_applies(self, tmp_path):
        from manipipe.core.spec import load_spec

        resolved = load_spec(write(tmp_path, GOOD), overrides=["policy.params.alpha=0.5", "seed=9"])
        assert resolved.spec.seed == 9
        assert resolved.configs["policy"].alpha == 0.5  # type: ignore[attr-defined]

    def test_bad_override_value(self, cli, problem_line, tmp_path):
        m = one_problem(cli, problem_line, str(write(tmp_path, GOOD)), "-o", "policy.params.alpha=abc")
        assert m["file"] == "<override -o #1>" and m["field"] == "policy.params.alpha"

    def test_override_without_equals(self, cli, problem_line, tmp_path):
        m = one_problem(cli, problem_line, str(write(tmp_path, GOOD)), "-o", "policy.params.alpha")
        assert "dotted.key=value" in m["message"]

    def test_override_unknown_key(self, cli, problem_line, tmp_path):
        m = one_problem(cli, problem_line, str(write(tmp_path, GOOD)), "-o", "policy.params.alhpa=0.3")
        assert m["file"] == "<override -o #1>" and "did you mean 'alpha'?" in m["message"]

    def test_override_through_a_scalar(self, cli, problem_line, tmp_path):
        m = one_problem(cli, problem_line, str(write(tmp_path, GOOD)), "-o", "seed.x=1")
        assert m["file"] == "<override -o #1>"

    def test_override_nan(self, cli, problem_line, tmp_path):
        m = one_problem(cli, problem_line, str(write(tmp_path, GOOD)), "-o", "train.threshold_start=.nan")
        assert m["field"] == "train.threshold_start"


def test_schema_includes_plugin_params(cli):
    import json

    code, out, _ = cli("schema")
    assert code == 0
    schema = json.loads(out)
    variants = schema["properties"]["perception"]["anyOf"][0]["oneOf"]
    threshold = next(v for v in variants if v["properties"]["plugin"]["const"] == "threshold")
    assert "method" in threshold["properties"]["params"]["properties"]
    assert threshold["properties"]["params"]["additionalProperties"] is False
    policy_names = {v["properties"]["plugin"]["const"] for v in schema["properties"]["policy"]["anyOf"][0]["oneOf"]}
    assert {"q_learning", "sarsa", "oracle", "random"} <= policy_names


@pytest.mark.parametrize(("override", "field"), [
    ("train.autonomous=true", "train.autonomous"),
    ("seed=false", "seed"),
    ("evaluate.milestones=[true, 2]", "evaluate.milestones"),
    ("policy.params.alpha=0.5", None),  # a float stays a float
])
def test_a_boolean_is_no_count(cli, problem_line, tmp_path, override, field):
    spec = write(tmp_path, GOOD + "evaluate: {scenarios: 2, max_steps: 3, milestones: [3]}\n")
    code, _, err = cli("validate", str(spec), "-o", override)
    if field is None:
        assert code == 0, err
        return
    match = one_problem(cli, problem_line, str(spec), "-o", override)
    assert match["field"] == field and "expects an integer, got a boolean" in match["message"]


def test_a_boolean_is_no_count_in_plugin_params(cli, problem_line, tmp_path):
    text = GOOD.replace("policy:\n  plugin: q_learning", "policy:\n  plugin: dqn")
    spec = write(tmp_path, text.replace("    alpha: 0.2\n", "    channels: true\n"))
    match = one_problem(cli, problem_line, str(spec))
    assert match["field"] == "policy.params.channels" and "expects an integer, got a boolean (true)" in match["message"]


def test_milestones_beyond_max_steps_are_refused(cli, problem_line, tmp_path):
    spec = write(tmp_path, GOOD + "evaluate:\n  max_steps: 10\n  milestones: [5, 12]\n")
    match = one_problem(cli, problem_line, str(spec))
    assert (match["line"], match["field"]) == ("22", "evaluate.milestones")
    assert "from 1 to max_steps (10), got [5, 12]" in match["message"]


def test_default_milestones_stay_inside_max_steps():
    from manipipe.core.spec import EvaluateSpec

    assert EvaluateSpec.model_validate({}).milestones == [12, 18]
    assert EvaluateSpec.model_validate({"max_steps": 14}).milestones == [12]
    assert EvaluateSpec.model_validate({"max_steps": 3}).milestones == [3]


def test_section_and_plugin_params_problems_come_in_one_pass(cli, problem_line, tmp_path):
    spec = write(tmp_path, "name: x\nseed: -1\nsimulator: {plugin: mujoco}\n"
                           "policy: {plugin: dqn, params: {channels: 0}}\nevaluate: {scenarios: 1}\n")
    code, _, err = cli("validate", str(spec))
    assert code == 2
    fields = [re.match(problem_line, line)["field"] for line in err.strip().splitlines()]
    assert fields == ["perception", "representation", "release", "task", "seed", "policy.params.channels"]


def test_an_override_that_adds_an_unknown_key_is_located_at_the_override(cli, tmp_path):
    spec = write(tmp_path, GOOD)
    code, _, err = cli("validate", str(spec), "-o", "foo.bar=1")
    assert code == 2 and err.startswith("<override -o #1>:1:") and "unknown key 'foo'" in err


@pytest.mark.parametrize(("override", "field", "expected"), [
    ("policy.params.alpha=true", "policy.params.alpha", "expects a number, got a boolean (true)"),
    ("policy.params.gamma=false", "policy.params.gamma", "expects a number, got a boolean (false)"),
    ("task.params.reward_gain=true", "task.params.reward_gain", "expects a number, got a boolean (true)"),
    ("policy.params.epsilon.start=true", "policy.params.epsilon.start", "expects a number, got a boolean (true)"),
    ("policy.params.epsilon.steps='5'", "policy.params.epsilon.steps", "expects an integer, got a string ('5')"),
    ("train.threshold_start='0.5'", "train.threshold_start", "expects a number, got a string ('0.5')"),
    ("evaluate.scenarios=1e23", "evaluate.scenarios", "1e+23 is far too large here: at most 100000"),
    ("train.autonomous=99999999999999999999", "train.autonomous", "less than or equal to 1000000"),
    ("seed=4294967296", "seed", "less than or equal to 4294967295"),
])
def test_numbers_are_strict_and_bounded(cli, problem_line, tmp_path, override, field, expected):
    spec = write(tmp_path, GOOD.replace("policy:\n  plugin: q_learning\n  params:\n    alpha: 0.2\n",
                                        "policy:\n  plugin: q_learning\n  params:\n    alpha: 0.2\n    epsilon: "
                                        "{start: 0.5, end: 0.1, steps: 5}\n") + "evaluate: {scenarios: 2}\n")
    assert cli("validate", str(spec))[0] == 0
    match = one_problem(cli, problem_line, str(spec), "-o", override)
    assert match["field"] == field and expected in match["message"], match.group(0)


def test_recipe_and_data_files_take_strict_numbers_too(repo, tmp_path):
    from manipipe.core.errors import SpecError
    from manipipe.core.spec import load_model_file
    from manipipe.plugins.perception.learned.training import TrainingRecipe
    from manipipe.plugins.tasks.rope_reshape.perception_data import PerceptionDataSpec

    for source, model, overrides, fields in [
        (repo / "examples" / "perception" / "data.yaml", PerceptionDataSpec, ["seed=true"], ["seed"]),
        (repo / "plugins" / "perception" / "learned" / "weights" / "rope.yaml", TrainingRecipe,
         ["steps=true", "learning_rate=true"], ["steps", "learning_rate"]),
    ]:
        load_model_file(source, model)  # as written, it loads
        with pytest.raises(SpecError) as info:
            load_model_file(source, model, overrides=overrides)
        assert [p.field for p in info.value.problems] == fields
        assert all("got a boolean (true)" in p.message for p in info.value.problems)


def test_a_component_built_in_code_takes_strict_numbers_too():
    from manipipe.core.errors import InputError
    from manipipe.registry import get_registry

    with pytest.raises(InputError, match=r"policy.params.epsilon.start: expects a number, got a boolean \(true\)"):
        get_registry().build("policy", "q_learning", {"epsilon": {"start": True}})


def test_a_spec_that_is_a_fifo_is_refused_without_opening_it(tmp_path):
    import os

    from manipipe.core.errors import SpecError
    from manipipe.core.yaml_loader import load_yaml_file

    fifo = tmp_path / "f.yaml"
    os.mkfifo(fifo)
    with pytest.raises(SpecError, match="it is a FIFO"):
        load_yaml_file(fifo)  # would wait for a writer forever if it were opened for reading
