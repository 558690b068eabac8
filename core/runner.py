"""``manipipe run``: validate a spec, build its components and run its protocols in a run directory."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from .errors import InputError, ManipipeError
from .spec import load_spec


def run_spec(spec_path: Path, *, overrides: Sequence[str], out: Path, block: Sequence[str]) -> int:
    """Run the spec at ``spec_path``; returns the process exit code.

    Raises:
        SpecError: the spec or an override is invalid (exit code 2).
        InputError: the spec lacks what a run needs.
    """
    resolved = load_spec(spec_path, overrides=overrides, block=block)
    spec = resolved.spec
    if spec.simulator is None:
        from manipipe.registry import get_registry

        known = ", ".join(get_registry(block=resolved.block).names("simulator")) or "none installed"
        raise InputError(f"{spec_path}: the spec has no 'simulator' section; `manipipe run` needs one "
                         f"(simulators: {known})")
    if spec.train is None and spec.evaluate is None:
        raise InputError(f"{spec_path}: the spec has neither a 'train' nor an 'evaluate' section: nothing to run")
    raise ManipipeError(
        "the closed perceive -> decide -> act loop is not available in this version of manipipe "
        "(it arrives with the MuJoCo backend); `manipipe validate` checks this spec"
    )
