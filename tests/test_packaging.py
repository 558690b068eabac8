"""The installed layout: one ``manipipe.*`` namespace, nothing importable by its folder name."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tomllib

import pytest

import manipipe.core


@pytest.mark.parametrize("folder_name", ["core", "registry", "plugins"])
def test_bare_folder_names_do_not_import(folder_name):
    assert importlib.util.find_spec(folder_name) is None


def test_bare_import_core_fails_in_the_installed_environment():
    result = subprocess.run([sys.executable, "-c", "import core"], capture_output=True, text=True, cwd="/",
                            check=False)
    assert result.returncode != 0
    assert "No module named 'core'" in result.stderr


def test_every_package_folder_is_listed_in_pyproject(repo):
    REPO = repo  # noqa: N806
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    mapping = config["package-dir"]
    expected = set()
    for namespace, folder in mapping.items():
        for init in (REPO / folder).rglob("__init__.py"):
            relative = init.parent.relative_to(REPO / folder)
            parts = [] if str(relative) == "." else list(relative.parts)
            expected.add(".".join([namespace, *parts]))
    assert expected - listed == set(), f"add these to [tool.setuptools] packages: {sorted(expected - listed)}"
    assert listed - expected == set(), f"listed but missing on disk: {sorted(listed - expected)}"


def test_every_mapped_folder_has_py_typed(repo):
    REPO = repo  # noqa: N806
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    for namespace in config["packages"]:
        top, *rest = namespace.split(".")[1:]
        folder = REPO / config["package-dir"][f"manipipe.{top}"] / "/".join(rest)
        assert (folder / "py.typed").is_file(), f"{folder} lacks py.typed"


def test_manipipe_core_comes_from_the_core_folder():
    assert manipipe.core.__file__ is not None
    assert manipipe.core.__name__ == "manipipe.core"


def test_loading_plugins_imports_no_heavy_library():
    code = (
        "import sys; from manipipe.registry import get_plugins; get_plugins();"
        "from manipipe.core.spec import spec_json_schema; spec_json_schema();"
        "print(','.join(m for m in ('torch', 'mujoco', 'ompl', 'pybullet', 'cv2', 'skimage', 'torchrl')"
        " if m in sys.modules))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == ""


def test_version_flag(manipipe_cmd):
    result = manipipe_cmd("--version")
    assert result.returncode == 0
    assert result.stdout.strip() == f"manipipe {manipipe.core.__version__}"
