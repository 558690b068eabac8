"""Run directories hold the resolved spec, the seed and the package versions."""

from __future__ import annotations

import json

import yaml

from manipipe.core.rundir import atomic_write_text, create_run_dir, package_versions
from manipipe.core.spec import load_spec


def test_run_dir_records_spec_seed_and_versions(repo, tmp_path):
    resolved = load_spec(repo / "examples" / "dlo_reshape_q_learning.yaml", overrides=["seed=11"])
    run_dir = create_run_dir(resolved, parent=tmp_path)
    assert run_dir.parent == tmp_path and run_dir.name.startswith("dlo_reshape_q_learning-")
    assert run_dir.name.endswith("-seed11")
    spec = yaml.safe_load((run_dir / "spec.yaml").read_text())
    assert spec["seed"] == 11 and spec["policy"]["plugin"] == "q_learning"
    meta = json.loads((run_dir / "run.json").read_text())
    assert meta["seed"] == 11 and meta["overrides"] == ["seed=11"] and meta["python"].count(".") == 2
    assert meta["versions"]["manipipe"] == "0.1.0" and meta["versions"]["numpy"]
    again = create_run_dir(resolved, parent=tmp_path)  # same second: a distinct directory
    assert again != run_dir and again.is_dir()


def test_atomic_write_leaves_no_temporary(tmp_path):
    target = tmp_path / "x.json"
    atomic_write_text(target, "{}")
    atomic_write_text(target, '{"a": 1}')
    assert json.loads(target.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


def test_package_versions_names_missing_packages_as_none():
    versions = package_versions(["numpy", "surely-not-a-distribution"])
    assert versions["numpy"].count(".") >= 1
    assert versions["surely-not-a-distribution"] is None
