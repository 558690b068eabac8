"""Backend-neutral appearance of the ``rope_on_table`` scene: the table texture and the distractor layout.

Everything here is plain numpy, drawn from a seeded :class:`numpy.random.Generator`, so that every
simulator backend that builds the same scene config with the same scene seed shows the same table
(texture pixels) and the same distractors (shapes, sizes, colours, poses); only how each engine
draws them differs. The draws happen in a fixed order (texture first, then distractors), which
backends must keep: :func:`scene_appearance` does both.

Conventions of :class:`Distractor` (MuJoCo's, converted by other backends): ``size`` holds
half-sizes (box: half extents; cylinder: radius and half height; capsule: radius and half length
of its cylinder part), the shape's axis is its local z, and ``quaternion`` is ``(w, x, y, z)``.
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .rope_on_table import RopeOnTableConfig

__all__ = [
    "ROPE_COLOUR_DISTANCE",
    "TABLE_COLOUR_DISTANCE",
    "Appearance",
    "Distractor",
    "colour_far_from",
    "distractors",
    "home_position",
    "scene_appearance",
    "smooth_noise",
    "table_texture",
]

ROPE_COLOUR_DISTANCE = 0.35
"""Smallest RGB distance between a distractor's colour and the rope's."""

TABLE_COLOUR_DISTANCE = 0.15
"""Smallest RGB distance between a distractor's colour and the (plain) table's."""

DistractorKind = Literal["box", "cylinder", "capsule"]
_KINDS: tuple[DistractorKind, ...] = ("box", "cylinder", "capsule")


@dataclass(frozen=True)
class Distractor:
    """A visual distractor on the table (it collides with nothing).

    Attributes:
        kind: ``box`` (a flat tile), ``cylinder`` (a flat disc) or ``capsule`` (a thin wire lying down).
        size: half-sizes: box ``(hx, hy, hz)``, cylinder ``(radius, half height)``, capsule
            ``(radius, half length of the cylinder part)``.
        position: world position of the shape's centre (m).
        quaternion: orientation ``(w, x, y, z)``; the shape's axis is its local z.
        rgba: colour, never close to the rope's or the plain table's.
    """

    kind: str
    size: tuple[float, ...]
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Appearance:
    """What a scene seed draws for a scene config: the table texture (None: plain) and the distractors."""

    texture: NDArray[np.uint8] | None
    distractors: tuple[Distractor, ...]


def smooth_noise(rng: np.random.Generator, size: int, cells: int) -> NDArray[np.float64]:
    """Value noise in [0, 1]: a ``cells`` x ``cells`` random lattice, smoothstep-interpolated to ``size`` px."""
    lattice = rng.random((cells + 1, cells + 1))
    t = np.linspace(0.0, float(cells), size, endpoint=False)
    i = np.minimum(t.astype(int), cells - 1)
    f = t - i
    f = f * f * (3.0 - 2.0 * f)
    rows = lattice[i][:, :] * (1.0 - f)[:, None] + lattice[i + 1] * f[:, None]
    out = rows[:, i] * (1.0 - f)[None, :] + rows[:, i + 1] * f[None, :]
    return np.asarray(out, dtype=np.float64)


def table_texture(size: int, rng: np.random.Generator) -> NDArray[np.uint8]:
    """A seeded wood-grain texture: warped growth rings along x plus fine noise, ``(size, size, 3)`` uint8 RGB.

    Tones stay light (well above the default dark rope) so the table is a confusing but fair background.
    """
    y, x = np.mgrid[0:size, 0:size] / float(size)
    warp = 0.25 * smooth_noise(rng, size, 4) + 0.05 * smooth_noise(rng, size, 16)
    cy = float(rng.uniform(-0.5, 1.5))
    rings = np.sqrt(((y - cy) * 1.0) ** 2 + ((x - 0.5) * 0.12) ** 2) + warp
    frequency = float(rng.uniform(9.0, 16.0))
    grain = 0.5 + 0.5 * np.sin(2.0 * math.pi * frequency * rings)
    grain = grain**2.5
    fine = smooth_noise(rng, size, max(8, size // 4))
    light = np.array([0.80, 0.65, 0.47]) + rng.uniform(-0.05, 0.05, size=3)
    dark = light * float(rng.uniform(0.68, 0.78))
    t = np.clip(0.75 * grain + 0.25 * fine, 0.0, 1.0)[..., None]
    rgb = light * (1.0 - t) + dark * t
    return np.asarray(np.clip(rgb * 255.0 + 0.5, 0, 255), dtype=np.uint8)


def colour_far_from(rng: np.random.Generator, avoid: list[tuple[tuple[float, float, float], float]],
                    ) -> tuple[float, float, float]:
    """A saturated random colour at least the given RGB distance from each colour to avoid.

    Args:
        rng: the generator to draw from.
        avoid: ``(colour, smallest distance)`` pairs.

    Returns:
        An RGB colour in [0, 1]; after 200 misses, the last draw.
    """
    colour = (0.9, 0.2, 0.2)
    for _ in range(200):
        hue, sat, val = float(rng.random()), float(rng.uniform(0.5, 1.0)), float(rng.uniform(0.55, 1.0))
        colour = colorsys.hsv_to_rgb(hue, sat, val)
        if all(float(np.linalg.norm(np.subtract(colour, c))) >= d for c, d in avoid):
            return colour
    return colour


def _yaw_quat(yaw: float) -> NDArray[np.float64]:
    return np.array([math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)])


def _quat_mul(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def distractors(scene: RopeOnTableConfig, rng: np.random.Generator) -> tuple[Distractor, ...]:
    """Seeded flat distractors lying in view: tiles (boxes), discs (cylinders) and thin wires (capsules).

    None is taller than the rope's radius, so the rope, which does not collide with them, always
    lies visibly on top; none has the rope's colour.
    """
    x0, x1, y0, y1 = scene.workspace()
    z = scene.table.height
    avoid = [(scene.rope.colour, ROPE_COLOUR_DISTANCE), (scene.table.colour, TABLE_COLOUR_DISTANCE)]
    flat = min(0.0015, 0.25 * scene.rope.radius)
    out: list[Distractor] = []
    for _ in range(scene.appearance.distractors):
        kind = _KINDS[int(rng.integers(len(_KINDS)))]
        yaw = float(rng.uniform(-math.pi, math.pi))
        quat = _yaw_quat(yaw)
        if kind == "box":
            size: tuple[float, ...] = (float(rng.uniform(0.01, 0.035)), float(rng.uniform(0.006, 0.025)), flat)
            height = flat
            reach = math.hypot(size[0], size[1])
        elif kind == "cylinder":
            size = (float(rng.uniform(0.008, 0.025)), flat)
            height = flat
            reach = size[0]
        else:
            radius = float(rng.uniform(0.25, 0.45)) * scene.rope.radius
            size = (radius, float(rng.uniform(0.02, 0.08)))
            height = radius
            reach = size[1] + radius
            quat = _quat_mul(quat, np.array([math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]))
        margin = min(reach, 0.25 * (x1 - x0), 0.25 * (y1 - y0))
        position = (float(rng.uniform(x0 + margin, x1 - margin)), float(rng.uniform(y0 + margin, y1 - margin)),
                    z + height)
        colour = colour_far_from(rng, avoid)
        out.append(Distractor(kind=kind, size=size, position=position,
                              quaternion=(float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3])),
                              rgba=(*colour, 1.0)))
    return tuple(out)


def scene_appearance(scene: RopeOnTableConfig, *, seed: int) -> Appearance:
    """The texture (textured and cluttered tables) and the distractors (cluttered) the scene seed draws.

    Every backend calls this, so one scene seed gives the same table and clutter on every engine.
    """
    rng = np.random.default_rng(seed)
    look = scene.appearance.table
    texture = table_texture(scene.appearance.texture_size, rng) if look in ("textured", "cluttered") else None
    parts = distractors(scene, rng) if look == "cluttered" else ()
    return Appearance(texture=texture, distractors=parts)


def home_position(scene: RopeOnTableConfig) -> NDArray[np.float64]:
    """Where the gripper parks: above the table's far (+y) edge, outside the camera's view."""
    x, y = scene.camera.look_at
    z = scene.table.height + max(0.15, 2.0 * scene.gripper.approach_height)
    z = min(z, scene.table.height + 0.5 * scene.camera.distance)
    _, half_view = (0.5 * v for v in scene.camera.view_extent())
    # The view shrinks linearly towards the camera; add a margin for the gripper's size.
    half_at_z = half_view * (scene.table.height + scene.camera.distance - z) / scene.camera.distance
    far_edge = max(y + 0.5 * scene.table.size_y, y + half_at_z + 0.05)
    return np.array([x, far_edge, z])
