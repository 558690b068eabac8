"""Target shapes for rope reshaping: a parametric catalogue and target files.

Every target is a key-point path in table-plane metres (world x, y on the table). The catalogue
(:data:`SHAPES`, grouped by family in :data:`SHAPE_FAMILIES`) holds canonical, dense polylines of
arbitrary scale; :func:`make_shape` resamples one to ``n_points`` and scales it to the rope
length, and :func:`target_library` places a set of them at seeded random poses inside a workspace.
Only the shapes of family ``"loop"`` cross themselves.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from manipipe.core.errors import InvalidInputError
from manipipe.core.validation import finite_float, integer

from .path import as_path, path_length, resample_path, scale_to_length

__all__ = [
    "SHAPES",
    "SHAPE_FAMILIES",
    "ShapeSpec",
    "TargetShape",
    "load_target_file",
    "make_shape",
    "shape_names",
    "target_library",
]

FloatArray = NDArray[np.float64]

_RANDOM_ROTATION_TRIES = 16
_SWEEP_ROTATIONS = 720
_NPY_MAGIC = b"\x93NUMPY"


@dataclass(frozen=True, eq=False)
class TargetShape:
    """A named target path.

    Attributes:
        name: Shape name (unique within a library).
        points: (n, 2) key points in table-plane metres, read-only.
        family: Shape family (``"arc"``, ``"letter"``, ..., ``"file"`` for loaded targets).
    """

    name: str
    points: FloatArray
    family: str

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidInputError(f"name: expected a non-empty string, got {self.name!r}")
        if not isinstance(self.family, str) or not self.family:
            raise InvalidInputError(f"family: expected a non-empty string, got {self.family!r}")
        pts = as_path(self.points, name="points")
        pts.setflags(write=False)
        object.__setattr__(self, "points", pts)

    @property
    def length(self) -> float:
        """Polyline length of ``points`` in metres."""
        return path_length(self.points)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TargetShape):
            return NotImplemented
        return (
            self.name == other.name and self.family == other.family and bool(np.array_equal(self.points, other.points))
        )

    def __hash__(self) -> int:
        return hash((self.name, self.family, self.points.tobytes()))


@dataclass(frozen=True)
class ShapeSpec:
    """A parametric shape of the catalogue.

    Attributes:
        name: Shape name.
        family: Shape family.
        build: Returns the canonical dense polyline (any scale, any pose).
        self_crossing: Whether the shape is meant to cross itself (loops).
    """

    name: str
    family: str
    build: Callable[[], FloatArray]
    self_crossing: bool = False


# --- generators -------------------------------------------------------------------------------

Piece = tuple[float, float]
"""A turtle piece ``(length, turn in radians)``: straight when turn == 0, a corner when length == 0."""


def _line(length: float) -> Piece:
    return (length, 0.0)


def _corner(deg: float) -> Piece:
    return (0.0, math.radians(deg))


def _arc(radius: float, deg: float) -> Piece:
    return (radius * abs(math.radians(deg)), math.radians(deg))


def _turtle(pieces: Sequence[Piece], heading_deg: float = 0.0) -> FloatArray:
    """Integrate a sequence of straight, circular-arc and corner pieces exactly."""
    x, y, th = 0.0, 0.0, math.radians(heading_deg)
    pts = [(x, y)]
    for length, turn in pieces:
        if length == 0.0:
            th += turn
            continue
        if turn == 0.0:
            x += length * math.cos(th)
            y += length * math.sin(th)
            pts.append((x, y))
            continue
        radius = length / turn  # signed: > 0 turns left
        steps = max(8, math.ceil(abs(math.degrees(turn))))
        for s in np.linspace(0.0, 1.0, steps + 1)[1:]:
            phi = th + turn * float(s)
            pts.append((x + radius * (math.sin(phi) - math.sin(th)), y - radius * (math.cos(phi) - math.cos(th))))
        x, y = pts[-1]
        th += turn
    return np.array(pts, dtype=np.float64)


def _zigzag(teeth: int) -> FloatArray:
    pieces: list[Piece] = []
    for k in range(2 * teeth):
        if k:
            pieces.append(_corner(-110.0 if k % 2 else 110.0))
        pieces.append(_line(1.0))
    return _turtle(pieces, heading_deg=55.0)


def _sine(periods: float) -> FloatArray:
    t = np.linspace(0.0, 1.0, 1201)
    amplitude = 0.15 / periods
    return np.stack([t, amplitude * np.sin(2.0 * math.pi * periods * t)], axis=1)


def _spiral() -> FloatArray:
    theta = np.linspace(0.0, 5.0 * math.pi, 2001)
    r = 0.15 + 0.85 * theta / (5.0 * math.pi)
    return np.stack([r * np.cos(theta), r * np.sin(theta)], axis=1)


def _bump() -> FloatArray:
    x = np.linspace(-1.0, 1.0, 801)
    return np.stack([x, 0.45 * np.exp(-((x / 0.3) ** 2))], axis=1)


def _trochoid(t_end: float) -> FloatArray:
    # Prolate trochoid: one curl per 2*pi of t.
    t = np.linspace(-math.pi, t_end, 1601)
    return np.stack([t - 2.0 * np.sin(t), -2.0 * np.cos(t)], axis=1)


def _meander() -> FloatArray:
    # A square wave with two teeth: right, up, right, down, right, up, right, down, right.
    up, down, run, rise = _corner(90.0), _corner(-90.0), _line(0.2), _line(0.4)
    tooth = [up, rise, down, run, down, rise, up, run]
    return _turtle([run, *tooth, *tooth])


def _spec(name: str, family: str, build: Callable[[], FloatArray], *, crossing: bool = False) -> ShapeSpec:
    return ShapeSpec(name=name, family=family, build=build, self_crossing=crossing)


def _t(pieces: Sequence[Piece], heading_deg: float = 0.0) -> Callable[[], FloatArray]:
    return partial(_turtle, tuple(pieces), heading_deg)


_CATALOGUE: tuple[ShapeSpec, ...] = (
    _spec("straight", "line", _t([_line(1.0)])),
    _spec("gentle_arc", "arc", _t([_arc(1.0, 60.0)])),
    _spec("arc", "arc", _t([_arc(1.0, 120.0)])),
    _spec("strong_arc", "arc", _t([_arc(1.0, 240.0)])),
    _spec("semicircle", "arc", _t([_arc(1.0, 180.0)])),
    _spec("c_shape", "arc", _t([_arc(1.0, 300.0)])),
    _spec("s_curve", "wave", _t([_arc(1.0, 180.0), _arc(1.0, -180.0)])),
    _spec("double_s", "wave", _t([_arc(1.0, 180.0), _arc(1.0, -180.0), _arc(1.0, 180.0), _arc(1.0, -180.0)])),
    _spec("u_shape", "letter", _t([_line(1.0), _arc(0.3, 180.0), _line(1.0)])),
    _spec("v_shape", "letter", _t([_line(1.0), _corner(140.0), _line(1.0)])),
    _spec("l_shape", "letter", _t([_line(1.0), _corner(90.0), _line(0.5)])),
    _spec("j_shape", "letter", _t([_line(1.0), _arc(0.25, 180.0), _line(0.15)])),
    _spec("hook", "letter", _t([_line(1.0), _arc(0.2, 270.0)])),
    _spec(
        "w_shape",
        "letter",
        _t(
            [_line(1.0), _corner(140.0), _line(0.6), _corner(-140.0), _line(0.6), _corner(140.0), _line(1.0)],
            -70.0,
        ),
    ),
    _spec(
        "m_shape",
        "letter",
        _t(
            [
                _line(1.0),
                _corner(-150.0),
                _line(0.577),
                _corner(120.0),
                _line(0.577),
                _corner(-150.0),
                _line(1.0),
            ],
            90.0,
        ),
    ),
    _spec(
        "n_shape",
        "letter",
        _t([_line(1.0), _corner(-150.0), _line(1.155), _corner(150.0), _line(1.0)], 90.0),
    ),
    _spec(
        "z_shape",
        "letter",
        _t([_line(1.0), _corner(-135.0), _line(math.sqrt(2.0)), _corner(135.0), _line(1.0)]),
    ),
    _spec("zigzag_3", "zigzag", partial(_zigzag, 3)),
    _spec("zigzag_4", "zigzag", partial(_zigzag, 4)),
    _spec("zigzag_5", "zigzag", partial(_zigzag, 5)),
    _spec("sine_1", "wave", partial(_sine, 1.0)),
    _spec("sine_1_5", "wave", partial(_sine, 1.5)),
    _spec("sine_2", "wave", partial(_sine, 2.0)),
    _spec("sine_2_5", "wave", partial(_sine, 2.5)),
    _spec("omega", "letter", _t([_line(0.5), _corner(120.0), _arc(0.5, -240.0), _corner(120.0), _line(0.5)])),
    _spec("step", "step", _t([_line(0.6), _arc(0.15, 90.0), _line(0.3), _arc(0.15, -90.0), _line(0.6)])),
    _spec("open_loop", "arc", _t([_arc(1.0, 340.0)])),
    _spec("spiral", "spiral", _spiral),
    _spec("question_mark", "letter", _t([_arc(0.3, -270.0), _arc(0.15, 90.0), _line(0.35)], 90.0)),
    _spec("bump", "wave", _bump),
    _spec("meander", "step", _meander),
    _spec("hairpin", "letter", _t([_line(1.0), _arc(0.08, 180.0), _line(1.0)])),
    _spec("alpha_loop", "loop", partial(_trochoid, math.pi), crossing=True),
    _spec("double_loop", "loop", partial(_trochoid, 3.0 * math.pi), crossing=True),
)

SHAPES: Mapping[str, ShapeSpec] = MappingProxyType({s.name: s for s in _CATALOGUE})
"""Every catalogue shape by name, in catalogue order (the order :func:`target_library` uses)."""


def _families() -> Mapping[str, Mapping[str, ShapeSpec]]:
    grouped: dict[str, dict[str, ShapeSpec]] = {}
    for spec in _CATALOGUE:
        grouped.setdefault(spec.family, {})[spec.name] = spec
    return MappingProxyType({k: MappingProxyType(v) for k, v in grouped.items()})


SHAPE_FAMILIES: Mapping[str, Mapping[str, ShapeSpec]] = _families()
"""Catalogue shapes grouped by family: ``SHAPE_FAMILIES[family][name]``."""


def shape_names() -> list[str]:
    """Names of all catalogue shapes, in catalogue order."""
    return list(SHAPES)


# --- building and placing ---------------------------------------------------------------------


def _normalised(points: ArrayLike, cable_length: float, n_points: int) -> FloatArray:
    pts = scale_to_length(resample_path(points, n_points), cable_length)
    centre = (pts.min(axis=0) + pts.max(axis=0)) / 2.0
    return np.asarray(pts - centre, dtype=np.float64)


def make_shape(name: str, *, cable_length: float, n_points: int = 64) -> TargetShape:
    """One catalogue shape, resampled to ``n_points`` and scaled to length ``cable_length``.

    The shape is in its canonical orientation, centred on its bounding box at the origin.

    Raises:
        InvalidInputError: On an unknown name or bad sizes.
    """
    if name not in SHAPES:
        raise InvalidInputError(f"name: unknown shape {name!r}; valid shapes: {', '.join(SHAPES)}")
    length = finite_float("cable_length", cable_length, positive=True)
    n = integer("n_points", n_points, minimum=2)
    spec = SHAPES[name]
    return TargetShape(name=spec.name, points=_normalised(spec.build(), length, n), family=spec.family)


def _rotate(points: FloatArray, angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    return np.asarray(points @ np.array([[c, s], [-s, c]]), dtype=np.float64)


def _workspace(workspace: Sequence[float], margin: float) -> tuple[FloatArray, FloatArray]:
    try:
        values = [float(v) for v in workspace]
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"workspace: expected (x_min, x_max, y_min, y_max) numbers, got {workspace!r}") from exc
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise InvalidInputError(f"workspace: expected 4 finite numbers (x_min, x_max, y_min, y_max), got {workspace!r}")
    x_min, x_max, y_min, y_max = values
    if not (x_min < x_max and y_min < y_max):
        raise InvalidInputError(f"workspace: expected x_min < x_max and y_min < y_max, got {workspace!r}")
    mg = finite_float("margin", margin, minimum=0.0)
    lo = np.array([x_min + mg, y_min + mg])
    hi = np.array([x_max - mg, y_max - mg])
    if not np.all(lo < hi):
        raise InvalidInputError(f"margin: {mg} leaves no room inside workspace {tuple(values)}")
    return lo, hi


def _place(
    points: FloatArray, lo: FloatArray, hi: FloatArray, rng: np.random.Generator, name: str, where: str
) -> FloatArray:
    room = hi - lo

    def extent(angle: float) -> FloatArray:
        rot = _rotate(points, angle)
        return np.asarray(rot.max(axis=0) - rot.min(axis=0), dtype=np.float64)

    chosen: float | None = None
    for angle in rng.uniform(-math.pi, math.pi, size=_RANDOM_ROTATION_TRIES):
        if np.all(extent(float(angle)) <= room):
            chosen = float(angle)
            break
    if chosen is None:
        start = float(rng.uniform(-math.pi, math.pi))
        sweep = start + np.linspace(0.0, 2.0 * math.pi, _SWEEP_ROTATIONS, endpoint=False)
        fitting = [float(a) for a in sweep if np.all(extent(float(a)) <= room)]
        if not fitting:
            raise InvalidInputError(
                f"workspace: shape {name!r} does not fit inside {where} at any rotation; "
                "use a larger workspace, a smaller margin or a shorter rope"
            )
        chosen = fitting[int(rng.integers(len(fitting)))]
    rot = _rotate(points, chosen)
    mn = rot.min(axis=0)
    spare = room - (rot.max(axis=0) - mn)
    offset = lo - mn + rng.uniform(0.0, 1.0, size=2) * np.maximum(spare, 0.0)
    # The clip only absorbs floating-point rounding (at most a few ulps).
    return np.asarray(np.clip(rot + offset, lo, hi), dtype=np.float64)


def target_library(
    *,
    cable_length: float,
    workspace: Sequence[float],
    n_points: int = 64,
    rng: np.random.Generator,
    count: int = 30,
    margin: float = 0.0,
) -> list[TargetShape]:
    """A library of ``count`` target shapes at seeded random poses inside the workspace.

    Shapes are taken in catalogue order (:data:`SHAPES`); when ``count`` exceeds the catalogue
    size the catalogue is cycled and repeats are named ``"<name>#<cycle>"`` (e.g. ``"straight#2"``).
    Each shape is resampled to ``n_points``, scaled to polyline length ``cable_length``, rotated by a
    random angle and translated by a random offset so that all points lie inside
    ``workspace = (x_min, x_max, y_min, y_max)`` shrunk by ``margin`` on every side. The same
    generator state gives the same library.

    Raises:
        InvalidInputError: On bad arguments, or naming the shape and workspace when a shape does
            not fit at any rotation.
    """
    if not isinstance(rng, np.random.Generator):
        raise InvalidInputError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    length = finite_float("cable_length", cable_length, positive=True)
    n = integer("n_points", n_points, minimum=2)
    total = integer("count", count, minimum=1)
    lo, hi = _workspace(workspace, margin)
    where = f"workspace {tuple(float(v) for v in workspace)} shrunk by margin {float(margin):g}"
    names = list(SHAPES)
    library: list[TargetShape] = []
    for idx in range(total):
        cycle, pos = divmod(idx, len(names))
        spec = SHAPES[names[pos]]
        base = _normalised(spec.build(), length, n)
        placed = _place(base, lo, hi, rng, spec.name, where)
        label = spec.name if cycle == 0 else f"{spec.name}#{cycle + 1}"
        library.append(TargetShape(name=label, points=placed, family=spec.family))
    return library


# --- target files -----------------------------------------------------------------------------

_VALID_CONTENT = 'valid: JSON {"points": [[x, y], ...]} or a bare list [[x, y], ...], or a .npy (n, 2) float array'


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _file_error(path: Path, problem: str) -> InvalidInputError:
    return InvalidInputError(_one_line(f"{path}: {problem}"))


def _json_points(path: Path, raw: bytes) -> tuple[Any, str | None]:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _file_error(path, f"not valid UTF-8 text (byte {exc.start}); JSON target files must be UTF-8") from exc
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise _file_error(
            path, f"invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}; {_VALID_CONTENT}"
        ) from exc
    name: str | None = None
    if isinstance(data, dict):
        if "points" not in data:
            raise _file_error(path, f'JSON object has no "points" key; {_VALID_CONTENT}')
        if isinstance(data.get("name"), str) and data["name"].strip():
            name = data["name"].strip()
        data = data["points"]
    if not isinstance(data, list) or not all(
        isinstance(p, list) and len(p) == 2 and all(isinstance(c, int | float) and not isinstance(c, bool) for c in p)
        for p in data
    ):
        raise _file_error(path, f"points must be a list of [x, y] number pairs; {_VALID_CONTENT}")
    return data, name


def _npy_points(path: Path, raw: bytes) -> FloatArray:
    if not raw.startswith(_NPY_MAGIC):
        raise _file_error(path, f"not a .npy file (no NUMPY header); {_VALID_CONTENT}")
    try:
        arr = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise _file_error(path, f"cannot load the .npy array ({exc}); {_VALID_CONTENT}") from exc
    if not isinstance(arr, np.ndarray) or arr.dtype.kind not in "iuf":
        kind = arr.dtype if isinstance(arr, np.ndarray) else type(arr).__name__
        raise _file_error(path, f"expected a numeric (int or float) array, got dtype {kind}; {_VALID_CONTENT}")
    return np.asarray(arr, dtype=np.float64)


def load_target_file(
    path: str | os.PathLike[str], *, cable_length: float, n_points: int = 64, tolerance: float = 0.05
) -> TargetShape:
    """Load a target path in table-plane metres from a ``.json`` or ``.npy`` file.

    JSON files hold ``{"points": [[x, y], ...]}`` (an optional ``"name"`` string names the shape)
    or a bare list of pairs; ``.npy`` files hold an (n, 2) numeric array (loaded with
    ``allow_pickle=False``). The path must have at least 2 finite points and a polyline length
    within ``tolerance`` (relative) of ``cable_length``; it is then resampled to ``n_points``.

    Returns:
        A :class:`TargetShape` of family ``"file"``, named after the file unless the JSON names it.

    Raises:
        InvalidInputError: With one line that starts with the file path, names the problem and
            what is valid.
    """
    length = finite_float("cable_length", cable_length, positive=True)
    n = integer("n_points", n_points, minimum=2)
    tol = finite_float("tolerance", tolerance, minimum=0.0)
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".json", ".npy"):
        raise _file_error(p, f"unknown extension {p.suffix or '(none)'!r}; valid extensions: .json, .npy")
    if not p.exists():
        raise _file_error(p, "file not found; expected an existing .json or .npy target file")
    if not p.is_file():
        raise _file_error(p, "not a regular file; expected a .json or .npy target file")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise _file_error(p, f"cannot read the file ({exc.strerror or exc}); check its permissions") from exc
    name: str | None = None
    if suffix == ".json":
        data, name = _json_points(p, raw)
        arr = np.array(data, dtype=np.float64).reshape(-1, 2)
    else:
        arr = _npy_points(p, raw)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise _file_error(p, f"expected points of shape (n, 2), got shape {arr.shape}; {_VALID_CONTENT}")
    if arr.shape[0] < 2:
        raise _file_error(p, f"expected at least 2 points, got {arr.shape[0]}; a target path needs both end points")
    if not np.all(np.isfinite(arr)):
        raise _file_error(p, "points contain NaN or infinity; expected finite coordinates in metres")
    found = path_length(arr)
    if abs(found - length) > tol * length:
        raise _file_error(
            p,
            f"path length {found:.6g} m differs from cable_length {length:.6g} m by more than "
            f"{tol:.3g} (relative); expected a path {length:.6g} m long within that tolerance",
        )
    return TargetShape(name=name or p.stem, points=resample_path(arr, n), family="file")
