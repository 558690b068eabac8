"""Parameters of the learned rope perceptions (pydantic only: no torch import)."""

from __future__ import annotations

import stat
from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationInfo, field_validator

from manipipe.core.config import ComponentConfig, spec_relative

__all__ = ["MAX_WEIGHTS_BYTES", "DloEndpointsConfig", "DloSegmentationConfig", "weights_file_problem"]

_WEIGHTS = ("The weights file (`manipipe perception-train` writes one; a relative path starts from the spec file's "
            "folder; checked when the spec is validated); 'shipped': the package's own, trained on renders of both "
            "engines by the recipe beside them.")

MAX_WEIGHTS_BYTES = 1 << 30
"""The largest weights file read (1 GiB; the shipped one is under 2 MB)."""

_KINDS = ("segmentation", "endpoints", "rope")
_TRAIN = "train them with `manipipe perception-train RECIPE --out DIR` (DIR/weights.ckpt) or use 'shipped'"


def _pickle_strings(data: bytes, limit: int = 64) -> list[str]:
    """The first ``limit`` strings of a pickle, read opcode by opcode (nothing is unpickled or imported)."""
    import pickletools

    strings: list[str] = []
    try:
        for opcode, argument, _ in pickletools.genops(data):
            if isinstance(argument, str) and "UNICODE" in opcode.name:
                strings.append(argument)
                if len(strings) >= limit:
                    break
    except Exception:  # any malformed pickle: what was read so far is all there is
        pass
    return strings


def weights_file_problem(path: Path, kind: str) -> str | None:
    """Why ``path`` is not a weights file of this package for ``kind`` (a ``rope`` file serves both), or None.

    A cheap check of the file's frame, without torch: a regular file of at most :data:`MAX_WEIGHTS_BYTES`,
    a complete torch zip archive (every member's checksum right) whose header says it is a manipipe
    weights file (``format`` ``manipipe.training`` and a network ``kind``), read opcode by opcode, never
    unpickled. Whether its tensors fit the network is checked when the component is built.
    """
    import zipfile

    try:
        info = path.stat()
    except FileNotFoundError:
        return f"no weights file here (no such file); {_TRAIN}"
    except OSError as error:
        return f"cannot read the weights file ({error.strerror or type(error).__name__})"
    if stat.S_ISDIR(info.st_mode):
        return "a directory, not a weights file (give the file, e.g. DIR/weights.ckpt)"
    if not stat.S_ISREG(info.st_mode):
        return "not a regular file; a weights file is one `manipipe perception-train` wrote"
    if info.st_size == 0:
        return f"the weights file is empty; {_TRAIN}"
    if info.st_size > MAX_WEIGHTS_BYTES:
        return f"the weights file is {info.st_size / 2**30:.1f} GiB, more than this package reads (1 GiB)"
    try:
        with path.open("rb") as handle:
            magic = handle.read(4)
            if magic != b"PK\x03\x04":
                return ("not a weights file: not a torch file (a weights file is one `manipipe perception-train` "
                        "wrote)")
            with zipfile.ZipFile(handle) as archive:
                pickles = [name for name in archive.namelist() if name.endswith("data.pkl")]
                if not pickles:
                    return "not a weights file: a zip archive, not a torch file"
                if archive.testzip() is not None:
                    return "the weights file is corrupt (a checksum does not match); write it again or use another"
                header = archive.read(pickles[0])
    except OSError as error:
        return f"cannot read the weights file ({error.strerror or type(error).__name__})"
    except (zipfile.BadZipFile, EOFError, ValueError, RuntimeError):
        return "the weights file is truncated or corrupt (not a complete torch file); write it again or use another"
    strings = _pickle_strings(header, limit=8)  # {"format": ..., "version": 1, "kind": ..., ...} as written
    if strings[:2] != ["format", "manipipe.training"]:
        return "not a weights file: a torch file of another program (no manipipe weights header)"
    found = strings[4] if len(strings) > 4 and strings[3] == "kind" else ""
    if found not in _KINDS:
        return ("not a weights file: another manipipe file (no network kind), e.g. a training checkpoint; the "
                "weights are the run folder's weights.ckpt")
    if found not in (kind, "rope"):
        return f"holds {found} weights, this component needs {kind} weights (or rope weights: both heads)"
    return None


def _checked_weights(value: str, info: ValidationInfo, kind: str) -> str:
    """``value`` resolved from the spec's folder and checked (:func:`weights_file_problem`), for a spec's params."""
    if value in ("", "shipped") or not isinstance(info.context, dict):  # built in code: checked when loaded
        return value
    path = spec_relative(value, info)
    problem = weights_file_problem(path, kind)
    if problem is not None:
        raise ValueError(f"{path}: {problem}")
    return str(path)


class DloSegmentationConfig(ComponentConfig):
    """How :class:`~manipipe.plugins.perception.learned.segmentation.DloSegmentationPerception` segments cables."""

    weights: str = Field(default="shipped", description=_WEIGHTS)
    threshold: float = Field(default=0.5, gt=0.0, lt=1.0, description="Cable probability above which a pixel is cable.")
    keep: Literal["largest", "all"] = Field(default="largest",
                      description="largest: the largest connected piece of the mask is the rope; all: every cable.")
    min_area_px: int = Field(default=30, ge=1, description="Pieces of the mask smaller than this are dropped.")
    n_keypoints: int = Field(default=64, ge=2, le=1000, description="Key points of the skeleton path.")
    threads: int = Field(default=1, ge=0, le=256, description="torch threads for inference (0: torch's default).")
    refine: Literal["guided", "none"] = Field(
        default="guided",
        description="How the network's coarse mask is brought to the frame's size. guided: the fast guided filter "
        "(He and Sun 2015) with the frame as the colour guide, so the mask's edges follow the frame's at its "
        "resolution; none: its logits bilinearly upsampled (the mask edges of the network's input scale).")
    refine_radius_px: float = Field(default=8.0, gt=0.0, le=100.0,
                                    description="The guided filter's window radius, in frame pixels.")
    refine_eps: float = Field(default=3e-4, gt=0.0, le=1.0,
                              description="The guided filter's regulariser (colour variance, colour in [0, 1]): "
                              "larger follows the frame's edges less.")

    @field_validator("weights")
    @classmethod
    def _weights_file(cls, value: str, info: ValidationInfo) -> str:
        return _checked_weights(value, info, "segmentation")


class DloEndpointsConfig(ComponentConfig):
    """How :class:`~manipipe.plugins.perception.learned.endpoints.DloEndpointsPerception` detects rope ends."""

    weights: str = Field(default="shipped", description=_WEIGHTS)
    threshold: float = Field(default=0.3, gt=0.0, lt=1.0, description="Detection score threshold.")
    top_k: int = Field(default=6, ge=2, le=100, description="At most this many candidates are kept.")
    min_distance_px: float = Field(default=8.0, ge=0.0, le=500.0,
                                   description="Non-maximum suppression: a weaker peak this close to a stronger "
                                   "one is dropped.")
    box_px: float = Field(default=12.0, gt=0.0, le=500.0, description="Half side of an end point's box in the mask.")
    threads: int = Field(default=1, ge=0, le=256, description="torch threads for inference (0: torch's default).")

    @field_validator("weights")
    @classmethod
    def _weights_file(cls, value: str, info: ValidationInfo) -> str:
        return _checked_weights(value, info, "endpoints")
