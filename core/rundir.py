"""Run directories: where a run's resolved spec, versions, metrics and reports land."""

from __future__ import annotations

import datetime as dt
import errno
import importlib.metadata as metadata
import json
import os
import platform
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

from .errors import InputError
from .spec import ResolvedSpec

VERSIONED_PACKAGES = (
    "manipipe", "numpy", "pydantic", "pluggy", "gymnasium", "mujoco", "pybullet", "torch", "torchrl",
    "tensordict", "ompl", "opencv-python-headless", "scikit-image", "trimesh",
)


def package_versions(names: Iterable[str] = VERSIONED_PACKAGES) -> dict[str, str | None]:
    """Installed versions of distributions ``names`` (by default those that can change a run's numbers).

    Missing distributions map to None.
    """
    versions: dict[str, str | None] = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename, so readers never see half a file."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


def make_directory(path: Path, *, what: str) -> None:
    """Make ``path`` (and its parents); it must not exist yet.

    Raises:
        InputError: it cannot be made there (a file in the way, no permission, a read-only or virtual
            file system such as ``/proc``), naming the folder and why.
    """
    try:
        path.mkdir(parents=True)
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise InputError(f"--out {path.parent}: cannot make {what} {path.name} there ({reason})") from None


def check_output_directory(path: Path, *, option: str, what: str) -> None:
    """``path`` is a folder that exists or can be made, and files can be written in it; nothing is made.

    Raises:
        InputError: a file in the way, no permission, a read-only or virtual file system (``/proc``),
            naming the option and why: before any work starts.
    """
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(f"{option} {path}: cannot write {what} there ({existing} is a file, not a folder)")
    try:
        handle, probe = tempfile.mkstemp(prefix=".manipipe-probe-", dir=existing)
        os.close(handle)
        Path(probe).unlink()
    except OSError as error:  # a folder that exists yet takes no file (ENOENT) is a virtual file system: /proc
        reason = "a virtual file system" if error.errno == errno.ENOENT else error.strerror or type(error).__name__
        raise InputError(f"{option} {path}: cannot write {what} there ({reason})") from None


def create_run_dir(resolved: ResolvedSpec, *, parent: Path, name: str | None = None) -> Path:
    """Make ``parent/<name>-<UTC time>-seed<seed>`` holding the resolved spec, versions and seed.

    Args:
        resolved: the run's spec.
        parent: the folder the run directory is made in.
        name: the run directory's own name instead (an ablation's cell runs); it must not exist yet.
    """
    if name is not None:
        run_dir = parent / name
    else:
        stamp = dt.datetime.now(dt.UTC).strftime("%Y%m%d-%H%M%S")
        base = parent / f"{resolved.spec.name}-{stamp}-seed{resolved.spec.seed}"
        run_dir = base
        counter = 1
        while run_dir.exists():
            counter += 1
            run_dir = base.with_name(f"{base.name}-{counter}")
    make_directory(run_dir, what="the run directory")
    spec_data: dict[str, Any] = resolved.spec.model_dump(mode="json")
    atomic_write_text(run_dir / "spec.yaml", yaml.safe_dump(spec_data, sort_keys=False))
    meta = {
        "spec_file": resolved.file,
        "overrides": list(resolved.overrides),
        "blocked": list(resolved.block),
        "seed": resolved.spec.seed,
        "python": platform.python_version(),
        "versions": package_versions(),
    }
    atomic_write_text(run_dir / "run.json", json.dumps(meta, indent=2) + "\n")
    return run_dir
