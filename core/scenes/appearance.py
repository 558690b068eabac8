"""Backend-neutral appearance helpers: generated surface textures, contrasting colours, the gripper's home.

Plain numpy, drawn from a seeded :class:`numpy.random.Generator`, so that a task that describes
its scene with the same seed gets the same texture pixels and colours whatever the engine; only
how each engine draws them differs.
"""

from __future__ import annotations

import colorsys
import math

import numpy as np
from numpy.typing import NDArray

from .description import SceneDescription

__all__ = ["colour_far_from", "home_position", "photo_texture", "quat_mul", "smooth_noise", "table_texture",
           "yaw_quat"]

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

    Tones stay light (well above a dark object lying on it), a confusing but fair background.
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


def photo_texture(size: int, rng: np.random.Generator) -> NDArray[np.uint8]:
    """A seeded photograph-like background, ``(size, size, 3)`` uint8 RGB: noise, stripes and patches.

    Unlike :func:`table_texture` nothing keeps it light: its tones span dark to bright, its colours
    any hue, with a few sharp-edged patches (papers, mats, tape) and a stripe pattern (fabric, boards)
    at a random angle and period, so that no single threshold separates an object from it.
    """
    y, x = np.mgrid[0:size, 0:size] / float(size)
    base = np.array(colorsys.hsv_to_rgb(float(rng.random()), float(rng.uniform(0.0, 0.7)),
                                        float(rng.uniform(0.15, 1.0))))
    octaves = np.zeros((size, size))
    for cells, weight in ((2, 0.5), (6, 0.3), (24, 0.2)):
        octaves = octaves + weight * smooth_noise(rng, size, cells)
    rgb = base[None, None, :] * (1.0 + 0.8 * (octaves[..., None] - 0.5))
    tint = np.array(colorsys.hsv_to_rgb(float(rng.random()), float(rng.uniform(0.2, 0.8)), 1.0))
    rgb = rgb * (1.0 - 0.3 * smooth_noise(rng, size, 3)[..., None] * (1.0 - tint))
    angle = float(rng.uniform(0.0, math.pi))
    period = float(rng.uniform(0.02, 0.2))
    phase = (x * math.cos(angle) + y * math.sin(angle)) / period
    stripes = (0.5 + 0.5 * np.sin(2.0 * math.pi * phase)) ** float(rng.uniform(1.0, 4.0))
    rgb = rgb * (1.0 - float(rng.uniform(0.0, 0.35)) * stripes[..., None])
    for _ in range(int(rng.integers(2, 7))):
        colour = np.array(colorsys.hsv_to_rgb(float(rng.random()), float(rng.uniform(0.0, 1.0)),
                                              float(rng.uniform(0.1, 1.0))))
        centre, half = rng.uniform(0.0, 1.0, size=2), rng.uniform(0.04, 0.25, size=2)
        turn = float(rng.uniform(0.0, math.pi))
        du, dv = x - centre[0], y - centre[1]
        a, b = du * math.cos(turn) + dv * math.sin(turn), -du * math.sin(turn) + dv * math.cos(turn)
        inside = (np.abs(a) <= half[0]) & (np.abs(b) <= half[1]) if rng.random() < 0.6 else \
            (a / half[0]) ** 2 + (b / half[1]) ** 2 <= 1.0
        rgb[inside] = colour * (0.85 + 0.3 * smooth_noise(rng, size, 12)[inside, None])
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


def yaw_quat(yaw: float) -> NDArray[np.float64]:
    """The unit quaternion ``(w, x, y, z)`` of a rotation by ``yaw`` about z."""
    return np.array([math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)])


def quat_mul(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """The Hamilton product ``a * b`` of two ``(w, x, y, z)`` quaternions."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def home_position(scene: SceneDescription) -> NDArray[np.float64]:
    """Where the floating gripper parks: above the surface's far (+y) edge, outside the camera's view."""
    x, y = scene.camera.look_at
    z = scene.surface.height + max(0.15, 2.0 * scene.gripper.approach_height)
    z = min(z, scene.surface.height + 0.5 * scene.camera.distance)
    _, half_view = (0.5 * v for v in scene.camera.view_extent())
    # The view shrinks linearly towards the camera; add a margin for the gripper's size.
    half_at_z = half_view * (scene.surface.height + scene.camera.distance - z) / scene.camera.distance
    far_edge = max(y + 0.5 * scene.surface.size_y, y + half_at_z + 0.05)
    return np.array([x, far_edge, z])
