"""Training checkpoints: written atomically, read with ``torch.load(weights_only=True)``.

A checkpoint is one file ``RUN_DIR/checkpoints/training.ckpt`` holding a nested dict of tensors
and plain Python values only (numbers, strings, lists, dicts; numpy arrays travel as tensors
tagged ``{"__ndarray__": tensor}``), so loading it never runs pickled code. It is written to a
temporary file, flushed to disk and renamed over the previous one: a run killed at any instant
leaves either the previous checkpoint or the new one, never half of one.

torch is imported only when a checkpoint is written or read.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError

__all__ = ["CHECKPOINT_NAME", "TRAINING_FORMAT", "from_safe", "read_checkpoint", "to_safe", "write_checkpoint"]

TRAINING_FORMAT = "manipipe.training"
TRAINING_VERSION = 1
CHECKPOINT_NAME = Path("checkpoints") / "training.ckpt"
"""Where a run directory keeps its training checkpoint."""

_NDARRAY = "__ndarray__"


def to_safe(value: Any) -> Any:
    """``value`` with numpy arrays and scalars turned into tensors / Python numbers (weights_only-loadable)."""
    import torch

    if isinstance(value, np.ndarray):
        return {_NDARRAY: torch.from_numpy(np.ascontiguousarray(value).copy())}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: to_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_safe(v) for v in value]
    return value


def from_safe(value: Any) -> Any:
    """Undo :func:`to_safe`: tagged tensors become numpy arrays again."""
    if isinstance(value, dict):
        if set(value) == {_NDARRAY}:
            return value[_NDARRAY].numpy()
        return {k: from_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [from_safe(v) for v in value]
    return value


def write_checkpoint(path: Path, payload: dict[str, Any]) -> Path:
    """Write ``payload`` (tensors and plain values) to ``path`` atomically; returns ``path``."""
    import torch

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")  # one per process: two runs may write one log
    with tmp.open("wb") as handle:
        torch.save({"format": TRAINING_FORMAT, "version": TRAINING_VERSION, **payload}, handle)
        handle.flush()
        os.fsync(handle.fileno())
    tmp.replace(path)
    return path


def load_torch_file(path: Path, *, what: str, remedy: str = "write it again or use another") -> Any:
    """``torch.load(path, weights_only=True)`` on the CPU, every failure one line in manipipe's words.

    Torch's own text is never shown: it is cut mid-sentence on one line, and for a pickle it suggests
    ``weights_only=False``, which would run the file's code.

    Args:
        path: the file.
        what: what the file should be (``training checkpoint``, ``dqn checkpoint``): named in messages.
        remedy: what to do about a truncated or corrupt file (after a semicolon in the message).

    Raises:
        InputError: the file is missing, unreadable, truncated or corrupt, or holds Python objects
            (a foreign or tampered pickle: never unpickled).
    """
    import pickle
    import warnings
    import zipfile

    if path.is_dir():
        raise InputError(f"{path}: a directory, not a {what}")
    if not path.is_file():
        raise InputError(f"{path}: no {what} here (no such file)")
    try:
        with path.open("rb") as handle:  # what cannot be opened is unreadable; what torch cannot parse, corrupt
            empty = not handle.read(1)
    except OSError as error:
        raise InputError(f"{path}: cannot read the {what} ({error.strerror or type(error).__name__})") from None
    corrupt = f"{path}: not a {what}: the file is {{}} (not a complete torch file); {remedy}"
    if empty:
        raise InputError(corrupt.format("empty"))
    import torch

    try:
        with warnings.catch_warnings():  # torch warns about foreign pickle protocols on stderr: one line is ours
            warnings.simplefilter("ignore")
            return torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, zipfile.BadZipFile, ValueError, OSError) as error:
        text = str(error)
        if "unsupported global" in text.lower():  # a class or function to import: objects manipipe never writes
            raise InputError(f"{path}: not a {what}: it holds Python objects that manipipe never writes (a foreign "
                             "or tampered pickle); it was not unpickled. Use a file manipipe wrote") from None
        raise InputError(corrupt.format("truncated or corrupt")) from None
    except Exception:  # torch raises many kinds for foreign bytes
        raise InputError(f"{path}: not a {what}: torch cannot read it as one (truncated, corrupt or of another "
                         f"program); {remedy}") from None


TRAINING_REMEDY = ("delete it to start the run again from transition 0 (a run writes its checkpoints atomically: "
                   "this one was damaged afterwards)")
"""What to do about a damaged training checkpoint."""


def read_checkpoint(path: Path, *, what: str = "training checkpoint", remedy: str = TRAINING_REMEDY) -> dict[str, Any]:
    """Read a checkpoint written by :func:`write_checkpoint`.

    Args:
        path: the file.
        what: what the file should be, named in messages (a weights file, a demonstrations recording
            are written as checkpoints too).
        remedy: what to do about a truncated or corrupt file.

    Raises:
        InputError: the file is missing, corrupt, not a manipipe training checkpoint, or of another version.
    """
    payload = load_torch_file(path, what=what, remedy=remedy)
    if not isinstance(payload, dict) or payload.get("format") != TRAINING_FORMAT:
        raise InputError(f"{path}: not a manipipe {what} (no format {TRAINING_FORMAT!r} header)")
    if payload.get("version") != TRAINING_VERSION:
        raise InputError(f"{path}: {what} version {payload.get('version')!r}; this manipipe reads "
                         f"version {TRAINING_VERSION}")
    return payload
