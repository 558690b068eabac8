"""Self-labelled rope frames on disk: an ordinary dataset folder of PNG images and JSON labels.

Layout (written by ``manipipe perception-data``, read by ``manipipe perception-train``)::

    DATASET/
      dataset.json            {"format": "manipipe.dlo_frames", "version": 1, ...how it was made}
      frames/000000.png       the RGB render
      frames/000000_rope.png  the manipulated rope's mask (0 / 255)
      frames/000000_cables.png every cable-like object's mask (the rope and distractor cables)
      frames/000000.json      {"path": [[u, v], ...] the rope's vertices projected, in rope order,
                               "endpoints": [[u, v], [u, v]], "boxes": [[u0, v0, u1, v1], x2],
                               "other_ends": [[u, v], ...] the other cables' end points (version 2),
                               "meta": {...}}

A frame is complete when its JSON exists: the images are written first, each through a temporary
name and a rename, then the JSON the same way, so an interrupted writer leaves at most one
incomplete frame, which the reader ignores and the writer overwrites when it resumes. Pixel
coordinates follow :mod:`manipipe.core.camera` (the centre of pixel column ``c`` is ``u = c + 0.5``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from manipipe.core.errors import InputError

__all__ = ["DATASET_FORMAT", "DATASET_VERSION", "DloDataset", "Frame", "add_other_ends", "frame_indices",
           "lacks_other_ends", "write_frame", "write_header"]

DATASET_FORMAT = "manipipe.dlo_frames"
DATASET_VERSION = 2
"""Version 2 adds ``other_ends`` (the other cables' end points); version 1 folders are still read."""

_READABLE_VERSIONS = (1, 2)


@dataclass(frozen=True)
class Frame:
    """One labelled render.

    Attributes:
        rgb: ``(H, W, 3)`` uint8 image.
        rope: ``(H, W)`` bool mask of the manipulated rope.
        cables: ``(H, W)`` bool mask of every cable-like object (the rope included).
        path: ``(n, 2)`` the rope's vertices projected, ``(u, v)`` pixels, in rope order.
        endpoints: ``(2, 2)`` the rope's two end points (the path's first and last points).
        other_ends: ``(2k, 2)`` the two end points of each other cable (``(0, 2)``: none), or None when
            the frame was written without them (dataset version 1).
        meta: how the frame was made (engine, appearance, seed, ...).
    """

    rgb: NDArray[np.uint8]
    rope: NDArray[np.bool_]
    cables: NDArray[np.bool_]
    path: NDArray[np.float64]
    endpoints: NDArray[np.float64]
    other_ends: NDArray[np.float64] | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)


def _stem(directory: Path, index: int) -> Path:
    return directory / "frames" / f"{index:06d}"


def _write_png(path: Path, image: NDArray[np.uint8]) -> None:
    tmp = path.with_name(f".{path.name}.tmp.png")
    if not cv2.imwrite(str(tmp), image):
        raise OSError(f"{path}: could not write the image")
    tmp.replace(path)


def _write_json(path: Path, payload: Mapping[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w") as handle:
        json.dump(payload, handle)
        handle.flush()
        os.fsync(handle.fileno())
    tmp.replace(path)


def write_header(directory: Path, info: Mapping[str, Any]) -> None:
    """Write ``dataset.json`` (the format header and ``info``: how the frames are made)."""
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "frames").mkdir(exist_ok=True)
    _write_json(directory / "dataset.json", {"format": DATASET_FORMAT, "version": DATASET_VERSION, **info})


def write_frame(directory: Path, index: int, frame: Frame) -> None:
    """Write frame ``index``: the images, then the labels (whose presence marks the frame complete)."""
    stem = _stem(directory, index)
    stem.parent.mkdir(parents=True, exist_ok=True)
    _write_png(stem.with_suffix(".png"),
               np.asarray(cv2.cvtColor(np.ascontiguousarray(frame.rgb), cv2.COLOR_RGB2BGR), dtype=np.uint8))
    _write_png(stem.with_name(stem.name + "_rope.png"), frame.rope.astype(np.uint8) * 255)
    _write_png(stem.with_name(stem.name + "_cables.png"), frame.cables.astype(np.uint8) * 255)
    boxes = [_box(point, frame.meta.get("rope_width_px", 8.0)) for point in frame.endpoints]
    labels: dict[str, Any] = {"path": np.round(frame.path, 3).tolist(),
                              "endpoints": np.round(frame.endpoints, 3).tolist(), "boxes": boxes}
    if frame.other_ends is not None:
        labels["other_ends"] = np.round(frame.other_ends, 3).reshape(-1, 2).tolist()
    _write_json(stem.with_suffix(".json"), {**labels, "meta": dict(frame.meta)})


def lacks_other_ends(directory: Path, index: int) -> bool:
    """Whether frame ``index``'s labels were written without the other cables' end points."""
    return "other_ends" not in json.loads(_stem(directory, index).with_suffix(".json").read_text())


def add_other_ends(directory: Path, index: int, other_ends: NDArray[np.float64]) -> None:
    """Add the other cables' end points to frame ``index``'s labels (atomically; the images are untouched)."""
    path = _stem(directory, index).with_suffix(".json")
    labels = json.loads(path.read_text())
    meta = labels.pop("meta", {})
    _write_json(path, {**labels, "other_ends": np.round(other_ends, 3).reshape(-1, 2).tolist(), "meta": meta})


def _box(point: NDArray[np.float64], width_px: float) -> list[float]:
    """An end point's bounding box (YOLO-style labels): a square of twice the rope's width around it."""
    half = float(width_px)
    return [round(float(point[0]) - half, 2), round(float(point[1]) - half, 2),
            round(float(point[0]) + half, 2), round(float(point[1]) + half, 2)]


def frame_indices(directory: Path) -> list[int]:
    """The indices of the complete frames in ``directory`` (those whose labels are written), sorted."""
    frames = directory / "frames"
    if not frames.is_dir():
        return []
    return sorted(int(p.stem) for p in frames.glob("[0-9]" * 6 + ".json"))


class DloDataset:
    """The complete frames of a dataset folder, read lazily.

    Raises:
        InputError: (at construction) no ``dataset.json``, another format or version, or no complete frame.
    """

    def __init__(self, directory: Path) -> None:
        self.directory = Path(directory)
        header = self.directory / "dataset.json"
        if not header.is_file():
            raise InputError(f"{header}: no dataset here (write one with `manipipe perception-data SPEC`)")
        try:
            self.info: dict[str, Any] = json.loads(header.read_text())
        except (OSError, ValueError) as error:
            raise InputError(f"{header}: not readable JSON ({error})") from None
        if self.info.get("format") != DATASET_FORMAT or self.info.get("version") not in _READABLE_VERSIONS:
            raise InputError(f"{header}: not a {DATASET_FORMAT} dataset of version 1 or 2 (format "
                             f"{self.info.get('format')!r}, version {self.info.get('version')!r})")
        self.indices = frame_indices(self.directory)
        if not self.indices:
            raise InputError(f"{self.directory / 'frames'}: no complete frame in the dataset")

    def __len__(self) -> int:
        return len(self.indices)

    def __iter__(self) -> Iterator[Frame]:
        return (self[i] for i in range(len(self)))

    def __getitem__(self, position: int) -> Frame:
        stem = _stem(self.directory, self.indices[position])
        labels_path = stem.with_suffix(".json")
        try:
            labels = json.loads(labels_path.read_text())
            rgb = _read_png(stem.with_suffix(".png"), colour=True)
            rope = _read_png(stem.with_name(stem.name + "_rope.png"), colour=False) > 127
            cables = _read_png(stem.with_name(stem.name + "_cables.png"), colour=False) > 127
            path = np.asarray(labels["path"], dtype=np.float64).reshape(-1, 2)
            endpoints = np.asarray(labels["endpoints"], dtype=np.float64).reshape(2, 2)
            other = labels.get("other_ends")
            other_ends = None if other is None else np.asarray(other, dtype=np.float64).reshape(-1, 2)
        except (OSError, ValueError, KeyError, TypeError) as error:
            raise InputError(f"{labels_path}: unreadable frame ({type(error).__name__}: {error})") from None
        if rope.shape != rgb.shape[:2] or cables.shape != rgb.shape[:2]:
            raise InputError(f"{labels_path}: the masks {rope.shape}, {cables.shape} do not match the image "
                             f"{rgb.shape[:2]}")
        return Frame(rgb=rgb, rope=rope, cables=cables, path=path, endpoints=endpoints, other_ends=other_ends,
                     meta=labels.get("meta", {}))


def _read_png(path: Path, *, colour: bool) -> NDArray[np.uint8]:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR if colour else cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise OSError(f"{path.name} is missing or not an image")
    return np.asarray(cv2.cvtColor(image, cv2.COLOR_BGR2RGB) if colour else image, dtype=np.uint8)
