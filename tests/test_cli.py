"""The manipipe command line: plugins, validate, schema, run, exit codes."""

from __future__ import annotations

import json

REQUIRED = {"threshold", "q_learning", "sarsa", "random", "random_free_point", "path_order", "oracle"}


def test_plugins_table_lists_the_foundation_components(manipipe_cmd):
    result = manipipe_cmd("plugins", env={"COLUMNS": "200"})
    assert result.returncode == 0, result.stderr
    for name in REQUIRED:
        assert name in result.stdout


def test_plugins_json_fields(cli):
    code, out, _ = cli("plugins", "--json")
    assert code == 0
    rows = json.loads(out)
    assert {row["name"] for row in rows} >= REQUIRED
    for row in rows:
        assert {"kind", "name", "origin", "distribution", "version", "status", "error"} <= set(row)
    oracle = next(row for row in rows if row["name"] == "oracle")
    assert oracle["kind"] == "policy" and oracle["origin"] == "built-in" and oracle["distribution"] == "manipipe"
    assert oracle["status"] == "available" and oracle["error"] is None


def test_validate_examples(cli, repo):
    specs = sorted(str(p) for p in (repo / "examples").glob("*.yaml"))
    assert specs
    code, out, err = cli("validate", *specs)
    assert code == 0, err
    assert out.count(": ok (") == len(specs)


def test_schema_is_json(cli, tmp_path):
    target = tmp_path / "schema.json"
    code, out, _ = cli("schema", "--output", str(target))
    assert code == 0 and "wrote" in out
    schema = json.loads(target.read_text())
    assert schema["title"] == "PipelineSpec" and "policy" in schema["properties"]


def test_run_without_simulator_is_bad_input(cli, tmp_path):
    spec = tmp_path / "no_sim.yaml"
    spec.write_text("name: no_sim\nperception: {plugin: threshold}\nrepresentation: {plugin: grid_path}\n"
                    "policy: {plugin: oracle}\nrelease: {plugin: projection}\ntask: {plugin: rope_reshape}\n"
                    "evaluate: {scenarios: 1}\n")
    code, _, err = cli("run", str(spec))
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "no 'simulator' section" in err


def test_run_bad_override_is_bad_input(cli, repo):
    code, _, err = cli("run", str(repo / "examples" / "dlo_reshape_mujoco.yaml"), "-o", "seed=-1")
    assert code == 2
    assert err.startswith("<override -o #1>:1:6: seed: ")


def test_usage_error_exit_code(manipipe_cmd):
    result = manipipe_cmd("validate")
    assert result.returncode == 2
    assert "Traceback" not in result.stderr


def test_no_command_prints_help(cli):
    code, out, _ = cli()
    assert code == 2 and "COMMAND" in out
