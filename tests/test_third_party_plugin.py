"""A real third-party plugin: its own distribution with an entry point, installed and discovered."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest


@pytest.fixture(scope="module")
def installed_plugin(repo, tmp_path_factory):
    """``examples/third_party_plugin`` pip-installed into a target folder put on PYTHONPATH."""
    target = tmp_path_factory.mktemp("site")
    build = tmp_path_factory.mktemp("build")
    source = build / "src"
    import shutil

    shutil.copytree(repo / "examples" / "third_party_plugin", source)  # keep build artefacts out of the repo
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--disable-pip-version-check", "--target", str(target), str(source)],
        check=True, capture_output=True, text=True, timeout=300,
    )
    return target, source


def test_plugins_json_shows_the_third_party_component(installed_plugin, manipipe_cmd):
    target, _ = installed_plugin
    result = manipipe_cmd("plugins", "--json", env={"PYTHONPATH": str(target)})
    assert result.returncode == 0, result.stderr
    rows = {(row["kind"], row["name"]): row for row in json.loads(result.stdout)}
    row = rows[("policy", "farthest_cell")]
    assert row["distribution"] == "manipipe-farthest-cell" and row["version"] == "0.2.0"
    assert row["origin"] == "third-party" and row["status"] == "available" and row["plugin"] == "farthest_cell"
    assert rows[("policy", "oracle")]["origin"] == "built-in"


def test_a_spec_using_it_validates(installed_plugin, manipipe_cmd, tmp_path):
    target, _ = installed_plugin
    spec = tmp_path / "spec.yaml"
    spec.write_text("name: third_party\nrepresentation: {plugin: grid_path}\n"
                    "policy: {plugin: farthest_cell, params: {explore_probability: 0.2}}\n"
                    "simulator: {plugin: mujoco}\nperception: {plugin: threshold}\nrelease: {plugin: projection}\n"
                    "task: {plugin: rope_reshape}\nevaluate: {scenarios: 1}\n")
    ok = manipipe_cmd("validate", str(spec), env={"PYTHONPATH": str(target)})
    assert ok.returncode == 0, ok.stderr
    bad = manipipe_cmd("validate", str(spec), "-o", "policy.params.explore_probability=2",
                       env={"PYTHONPATH": str(target)})
    assert bad.returncode == 2
    assert bad.stderr.startswith("<override -o #1>:1:35: policy.params.explore_probability: ")
    missing = manipipe_cmd("validate", str(spec))  # not installed here: an unknown policy
    assert missing.returncode == 2 and "no policy named 'farthest_cell'" in missing.stderr


def test_its_own_tests_pass_with_the_kit(installed_plugin):
    target, source = installed_plugin
    env = {**os.environ, "PYTHONPATH": str(target)}
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--import-mode=importlib",
         str(source / "tests")],
        cwd=source, env=env, capture_output=True, text=True, timeout=300, check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert " passed" in result.stdout
