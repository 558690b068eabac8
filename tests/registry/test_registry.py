"""The plugin registry: built-ins load like third parties, failures are isolated, clashes are named."""

from __future__ import annotations

import json
import textwrap
import types

import pytest
from pydantic import Field

from manipipe.core.config import ComponentConfig
from manipipe.core.errors import PluginError, UnknownPluginError
from manipipe.registry import ComponentRegistry, hookimpl, load_plugins

EXPECTED = {
    ("perception", "threshold"),
    ("representation", "grid_path"),
    ("release", "projection"),
    ("task", "rope_reshape"),
    ("policy", "q_learning"),
    ("policy", "sarsa"),
    ("policy", "random"),
    ("policy", "random_free_point"),
    ("policy", "path_order"),
    ("policy", "oracle"),
}


class TinyConfig(ComponentConfig):
    level: int = Field(1, ge=0)


def plugin_module(name: str, register) -> types.ModuleType:
    module = types.ModuleType(name)
    module.manipipe_register = hookimpl(register)  # type: ignore[attr-defined]
    return module


def test_builtins_load_through_entry_points():
    loaded = load_plugins()
    names = {(e.kind, e.name) for e in loaded.registry.entries()}
    assert names >= EXPECTED
    assert loaded.failures == []
    for entry in loaded.registry.entries():
        assert entry.origin is not None and entry.origin.builtin and entry.origin.distribution == "manipipe"
        assert entry.available, entry.error


def test_a_plugin_that_raises_is_reported_and_others_load():
    def register(registry):
        raise RuntimeError("boom while registering")

    loaded = load_plugins(extra_plugins=[("broken", plugin_module("broken_plugin", register))])
    (failure,) = loaded.failures
    assert failure.plugin == "broken" and "boom while registering" in failure.error
    assert {(e.kind, e.name) for e in loaded.registry.entries()} >= EXPECTED


def test_plugin_failing_on_import_is_reported_by_name(manipipe_cmd, tmp_path):
    (tmp_path / "exploding_plugin.py").write_text("raise ImportError('needs libfoo')\n")
    dist = tmp_path / "exploding_plugin-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: exploding-plugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[manipipe]\nexploding = exploding_plugin\n")
    result = manipipe_cmd("plugins", "--json", env={"PYTHONPATH": str(tmp_path)})
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(failed) == 1
    assert failed[0]["plugin"] == "exploding" and failed[0]["distribution"] == "exploding-plugin"
    assert "needs libfoo" in failed[0]["error"]
    assert {("policy", "oracle"), ("perception", "threshold")} <= {(r["kind"], r["name"]) for r in rows}


def test_name_clash_names_both_origins():
    def register(registry):
        registry.add("policy", "oracle", factory="x:Y", config=TinyConfig)

    loaded = load_plugins(extra_plugins=[("impostor", plugin_module("impostor_mod", register))])
    clashing = [e for e in loaded.registry.entries("policy") if e.name.split("@")[0] == "oracle"]
    assert len(clashing) == 2
    for entry in clashing:
        assert entry.status == "conflict"
        assert "manipipe 0.1.0" in entry.error and "impostor_mod" in entry.error
    with pytest.raises(PluginError, match="name clash"):
        loaded.registry.build("policy", "oracle", {})


def test_missing_dependency_makes_component_unavailable_with_install_hint():
    registry = ComponentRegistry()
    registry.add("simulator", "fancy", factory="x:Y", config=TinyConfig, requires=("no_such_engine_mod",),
                 extra="mujoco")
    (entry,) = registry.entries()
    assert entry.status == "unavailable"
    assert "missing no_such_engine_mod" in entry.error and "pip install 'manipipe[mujoco]'" in entry.error
    with pytest.raises(PluginError, match="unavailable"):
        registry.build("simulator", "fancy")


def test_unknown_name_suggests_and_lists():
    registry = load_plugins().registry
    with pytest.raises(UnknownPluginError) as info:
        registry.get("policy", "orcale")
    message = str(info.value)
    assert "did you mean 'oracle'?" in message and "q_learning" in message


@pytest.mark.parametrize("block", [["tabular"], ["no:tabular"], ["q_learning", "sarsa"],
                                   ["policy:q_learning", "policy:sarsa"]])
def test_block_list(block):
    registry = load_plugins(block=block).registry
    names = registry.names("policy")
    assert "q_learning" not in names and "sarsa" not in names
    assert "oracle" in names
    with pytest.raises(UnknownPluginError, match=r"blocked|no policy"):
        registry.get("policy", "q_learning")


def test_block_list_from_cli(cli):
    code, out, _ = cli("-p", "no:threshold", "plugins", "--json")
    assert code == 0
    assert "threshold" not in {row["name"] for row in json.loads(out)}


def test_block_list_from_spec(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text(textwrap.dedent("""\
        name: blocked
        plugins: {block: [sarsa]}
        policy: {plugin: sarsa}
    """))
    code, _, err = cli("validate", str(spec))
    assert code == 2
    assert f"{spec}:3:18: policy.plugin: no policy named 'sarsa' (it is blocked) known: " \
           "conveyor_oracle, dqn, oracle, path_order, q_learning, random, random_free_point" in err.strip().splitlines()


def test_registration_rejects_bad_entries():
    registry = ComponentRegistry()
    with pytest.raises(PluginError, match="unknown component kind 'polcy'; did you mean 'policy'"):
        registry.add("polcy", "x", factory="a:B", config=TinyConfig)
    with pytest.raises(PluginError, match="identifier"):
        registry.add("policy", "not a name", factory="a:B", config=TinyConfig)
    with pytest.raises(PluginError, match="ComponentConfig"):
        registry.add("policy", "x", factory="a:B", config=dict)  # type: ignore[arg-type]


def test_build_passes_only_accepted_context():
    from manipipe.core.spaces import DiscreteSpace

    registry = load_plugins().registry
    space = DiscreteSpace.grid(10, 16)
    policy = registry.build("policy", "random", {}, action_space=space, unrelated="ignored")
    assert policy.registry_name == "random" and policy.action_space is space
    release = registry.build("release", "projection", {}, action_space=space)
    assert release.registry_name == "projection"


def test_a_component_of_a_blocked_plugin_says_its_plugin_is_left_out(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("name: blocked\nsimulator: {plugin: mujoco}\npolicy: {plugin: q_learning}\n"
                    "evaluate: {scenarios: 1}\n")
    code, _, err = cli("-p", "no:tabular", "validate", str(spec))
    assert code == 2
    assert "policy.plugin: no policy named 'q_learning' (plugin left out: tabular)" in err

