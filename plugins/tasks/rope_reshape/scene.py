"""The rope application's scene, described once in backend-neutral elements for every engine.

:func:`describe` turns the task's ``scene`` params (:class:`~.scene_config.RopeOnTableConfig`)
into a :class:`~manipipe.core.scenes.description.SceneDescription`: the table, the rope (a cable
named ``rope``), the overhead camera and light, the robot, the table's texture and the clutter
(visual-only rigid objects) drawn from the scene seed, and the layout a reset lays the rope in:
the scenario's initial shape, else a seeded random rope or a library shape.
"""

from __future__ import annotations

import colorsys
import functools
import itertools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import ValidationError

from manipipe.core.errors import InputError, InvalidInputError
from manipipe.core.interfaces.component import format_validation_error
from manipipe.core.interfaces.simulator import Scene, Simulator
from manipipe.core.kinematics import quaternion_to_matrix
from manipipe.core.scenes.appearance import colour_far_from, photo_texture, quat_mul, table_texture, yaw_quat
from manipipe.core.scenes.cable_layout import chain_along, self_crossing
from manipipe.core.scenes.description import CableConfig, LightingConfig, RigidObject, SceneDescription
from manipipe.core.types import FloatArray, Scenario, ShapeGoal

from .dlo.path import as_path
from .dlo.targets import SHAPES, target_library
from .scene_config import RopeOnTableConfig

__all__ = ["CABLE_NAME", "build_scene", "describe", "distractor_cable_ends", "distractor_cables", "distractors",
           "initial_shape", "random_rope", "workspace_box"]

CABLE_NAME = "rope"
"""The rope's name in the scene; its vertex bodies are ``rope_<i>``."""

ROPE_COLOUR_DISTANCE = 0.35
"""Smallest RGB distance between a distractor's colour and the rope's."""

TABLE_COLOUR_DISTANCE = 0.15
"""Smallest RGB distance between a distractor's colour and the (plain) table's."""

_KINDS = ("box", "cylinder", "capsule")
_RANDOM_TRIES = 200


def build_scene(simulator: Simulator, params: RopeOnTableConfig | Mapping[str, Any] | None = None, *,
                seed: int) -> Scene:
    """A live rope scene on ``simulator`` from the task's ``scene`` params, without a whole pipeline.

    Raises:
        InputError: ``params`` are not valid rope-scene params (one line per problem).
    """
    if not isinstance(params, RopeOnTableConfig):
        try:
            params = RopeOnTableConfig.model_validate(dict(params or {}))
        except ValidationError as error:
            raise InputError(format_validation_error(error, prefix="scene")) from None
    return simulator.create_scene(describe(params, seed=seed), seed=seed)


def describe(config: RopeOnTableConfig, *, seed: int) -> SceneDescription:
    """The scene for ``config``; the texture (textured and cluttered tables) and the clutter are drawn from ``seed``.

    The draws happen in a fixed order (texture first, then distractors), so one scene seed gives
    the same table and clutter on every engine.
    """
    rng = np.random.default_rng(seed)
    look = config.appearance.table
    rope, lighting = config.rope, config.lighting
    if look == "hard":
        photo = photo_texture(config.appearance.texture_size, rng)
        texture: NDArray[np.uint8] | None = photo
        rope = rope.model_copy(update={"colour": _hard_rope_colour(photo, rng)})
        # the bands from a stream of their own: the scene's other draws stay those of an unbanded rope
        rope = _hard_rope_pattern(rope, np.random.default_rng([seed, 1]), config.appearance.patterned)
        lighting = _hard_light(config, rng)
        parts = (*distractors(config, rng), *distractor_cables(config, rng, rope_colour=rope.colour))
    else:
        texture = table_texture(config.appearance.texture_size, rng) if look in ("textured", "cluttered") else None
        parts = distractors(config, rng) if look == "cluttered" else ()
    return SceneDescription(
        name="rope_on_table", surface=config.table, texture=texture, cable=rope, cable_name=CABLE_NAME,
        layout=functools.partial(initial_shape, config), objects=parts, camera=config.camera,
        lighting=lighting, robot=config.robot, gripper=config.gripper, arm=config.arm, settle=config.settle,
        health=config.health,
    )


def _hard_rope_colour(texture: NDArray[np.uint8], rng: np.random.Generator) -> tuple[float, float, float]:
    """Any colour; a third of the time close to the table's mean colour (low contrast)."""
    if rng.random() < 1.0 / 3.0:
        mean = texture.reshape(-1, 3).mean(axis=0) / 255.0
        direction = rng.normal(size=3)
        colour = mean + direction / np.linalg.norm(direction) * float(rng.uniform(0.08, 0.2))
    else:
        colour = np.array(colorsys.hsv_to_rgb(float(rng.random()), float(rng.uniform(0.0, 1.0)),
                                              float(rng.uniform(0.05, 1.0))))
    r, g, b = (float(c) for c in np.clip(colour, 0.0, 1.0))
    return (r, g, b)


def _hard_rope_pattern(rope: CableConfig, rng: np.random.Generator, fraction: float) -> CableConfig:
    """``rope`` banded (``fraction`` of the time): 1-2 more colours, light, dark or any hue, bands of 1.5-6 cm."""
    if rng.random() >= fraction:
        return rope
    pattern = []
    for _ in range(int(rng.integers(1, 3))):
        kind = rng.random()
        value = float(rng.uniform(0.85, 1.0)) if kind < 0.3 else float(rng.uniform(0.0, 0.12)) if kind < 0.5 \
            else float(rng.uniform(0.3, 1.0))
        saturation = 0.0 if kind < 0.5 else float(rng.uniform(0.4, 1.0))
        r, g, b = colorsys.hsv_to_rgb(float(rng.random()), saturation, value)
        pattern.append((float(r), float(g), float(b)))
    return rope.model_copy(update={"pattern": tuple(pattern), "pattern_length": float(rng.uniform(0.015, 0.06))})


def _hard_light(config: RopeOnTableConfig, rng: np.random.Generator) -> LightingConfig:
    """The scene's light from a random direction up to 50 deg off vertical, of random strength, shine and tint."""
    tilt, azimuth = math.radians(float(rng.uniform(0.0, 50.0))), float(rng.uniform(-math.pi, math.pi))
    direction = (math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth), -math.cos(tilt))
    tint = colorsys.hsv_to_rgb(float(rng.random()), float(rng.uniform(0.0, 0.35)), 1.0)
    return config.lighting.model_copy(update={
        "direction": direction, "ambient": float(rng.uniform(0.15, 0.6)), "diffuse": float(rng.uniform(0.3, 0.85)),
        "specular": float(rng.uniform(0.0, 0.5)), "colour": tuple(float(c) for c in tint)})


def distractor_cables(scene: RopeOnTableConfig, rng: np.random.Generator, *,
                      rope_colour: tuple[float, float, float]) -> tuple[RigidObject, ...]:
    """Other cables lying on the table (visual-only capsule chains, group ``cable``), crossing the rope's area.

    Each is a smooth random curve of 0.3-1 rope lengths and 0.5-1.3 rope radii; a third share the
    rope's colour family. Half lie over the rope's height (they hide it where they cross), half
    under it. Nothing collides with them.
    """
    lo, hi = workspace_box(scene)
    table, radius = scene.table.height, scene.rope.radius
    out: list[RigidObject] = []
    for cable in range(scene.appearance.cables):
        thickness = float(rng.uniform(0.5, 1.3)) * radius
        length = float(rng.uniform(0.3, 1.0)) * scene.rope.length
        segment = max(min(0.02, length / 10.0), 2.5 * thickness)
        points = max(3, round(length / segment) + 1)
        try:
            path = random_rope(rng, n=points, segment=segment, radius=thickness, lo=lo, hi=hi)
        except InputError:
            continue  # no room for this one
        if rng.random() < 1.0 / 3.0:
            colour = np.clip(np.array(rope_colour) + rng.normal(0.0, 0.06, size=3), 0.0, 1.0)
        else:
            colour = np.array(colorsys.hsv_to_rgb(float(rng.random()), float(rng.uniform(0.0, 1.0)),
                                                  float(rng.uniform(0.05, 1.0))))
        over = bool(rng.random() < 0.5)
        z = table + (2.0 * radius + thickness if over else 0.3 * thickness)
        for k, (a, b) in enumerate(itertools.pairwise(path)):
            step = b - a
            quat = quat_mul(yaw_quat(math.atan2(step[1], step[0])),
                            np.array([math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]))
            middle = 0.5 * (a + b)
            out.append(RigidObject(
                name=f"cable_{cable}_{k}", kind="capsule", size=(thickness, 0.5 * float(np.linalg.norm(step))),
                position=(float(middle[0]), float(middle[1]), z),
                quaternion=(float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3])),
                rgba=(float(colour[0]), float(colour[1]), float(colour[2]), 1.0), collides=False, group="cable"))
    return tuple(out)


def distractor_cable_ends(description: SceneDescription) -> FloatArray:
    """``(2k, 3)`` world positions of the two ends of each of the :func:`distractor_cables` in ``description``.

    An end is the end of its chain's first or last capsule's axis (where a rope's end vertex would
    be; the rounded cap reaches one radius further). Empty ``(0, 3)`` when the scene has none.
    """
    chains: dict[int, list[RigidObject]] = {}
    for item in description.objects:
        if item.group == "cable" and item.kind == "capsule" and item.name.startswith("cable_"):
            chains.setdefault(int(item.name.split("_")[1]), []).append(item)
    ends: list[FloatArray] = []
    for chain in (sorted(parts, key=lambda o: int(o.name.split("_")[2])) for _, parts in sorted(chains.items())):
        for part, sign in ((chain[0], -1.0), (chain[-1], 1.0)):
            axis = quaternion_to_matrix(np.asarray(part.quaternion, dtype=np.float64))[:, 2]  # the capsule's own z
            ends.append(np.asarray(part.position, dtype=np.float64) + sign * float(part.size[1]) * axis)
    return np.array(ends, dtype=np.float64).reshape(-1, 3)


def distractors(scene: RopeOnTableConfig, rng: np.random.Generator) -> tuple[RigidObject, ...]:
    """Seeded flat distractors lying in view: tiles (boxes), discs (cylinders) and thin wires (capsules).

    None is taller than the rope's radius, so the rope, which does not collide with them, always
    lies visibly on top; none has the rope's colour. The wires are cable-like: group ``cable``.
    """
    x0, x1, y0, y1 = scene.workspace()
    z = scene.table.height
    avoid = [(scene.rope.colour, ROPE_COLOUR_DISTANCE), (scene.table.colour, TABLE_COLOUR_DISTANCE)]
    flat = min(0.0015, 0.25 * scene.rope.radius)
    out: list[RigidObject] = []
    for _ in range(scene.appearance.distractors):
        kind = _KINDS[int(rng.integers(len(_KINDS)))]
        yaw = float(rng.uniform(-math.pi, math.pi))
        quat = yaw_quat(yaw)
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
            quat = quat_mul(quat, np.array([math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]))
        margin = min(reach, 0.25 * (x1 - x0), 0.25 * (y1 - y0))
        position = (float(rng.uniform(x0 + margin, x1 - margin)), float(rng.uniform(y0 + margin, y1 - margin)),
                    z + height)
        colour = colour_far_from(rng, avoid)
        out.append(RigidObject(name=f"distractor_{len(out)}", kind=kind, size=size, position=position,
                               quaternion=(float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3])),
                               rgba=(*colour, 1.0), collides=False, group="cable" if kind == "capsule" else ""))
    return tuple(out)


def random_rope(rng: np.random.Generator, *, n: int, segment: float, radius: float,
                lo: FloatArray, hi: FloatArray) -> FloatArray:
    """A seeded smooth random rope inside the box ``[lo, hi]`` that does not cross itself.

    A random-heading walk of ``n - 1`` segments whose turning rate is a random sum of three sine
    modes; walks that do not fit the box or touch themselves are retried with gentler bends.

    Raises:
        InputError: When no walk fits (the rope is too long for the shrunk workspace).
    """
    room = hi - lo
    amplitude = float(rng.uniform(0.5, 2.0)) * math.pi
    s = (np.arange(n - 1) + 0.5) / max(n - 1, 1)
    for _ in range(_RANDOM_TRIES):
        weights = rng.normal(size=3) / np.arange(1, 4)
        phases = rng.uniform(0.0, 2.0 * math.pi, size=3)
        rate = sum(weights[j] * np.sin((j + 1) * math.pi * s + phases[j]) for j in range(3))
        turns = amplitude * rate / max(n - 1, 1)
        heading = float(rng.uniform(-math.pi, math.pi)) + np.concatenate([[0.0], np.cumsum(turns[1:])])
        steps = segment * np.stack([np.cos(heading), np.sin(heading)], axis=1)
        shape = np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
        low, extent = shape.min(axis=0), np.ptp(shape, axis=0)
        if np.all(extent <= room) and not self_crossing(shape, radius):
            offset = lo - low + rng.uniform(0.0, 1.0, size=2) * (room - extent)
            return np.asarray(shape + offset, dtype=np.float64)
        amplitude *= 0.9
    raise InputError(f"cannot lay a {segment * (n - 1):.3f} m rope inside the workspace {lo.tolist()}..{hi.tolist()}; "
                     "use a shorter rope, a smaller workspace_margin or a wider camera view")


def workspace_box(config: RopeOnTableConfig) -> tuple[FloatArray, FloatArray]:
    """The ``(lo, hi)`` corners of the table area in view, shrunk by ``workspace_margin``.

    Raises:
        InputError: When the margin leaves no room.
    """
    x0, x1, y0, y1 = config.workspace()
    margin = config.workspace_margin
    lo, hi = np.array([x0 + margin, y0 + margin]), np.array([x1 - margin, y1 - margin])
    if not np.all(lo < hi):
        raise InputError(f"workspace_margin {margin} leaves no room inside the camera's view {config.workspace()}")
    return lo, hi


def initial_shape(config: RopeOnTableConfig, rng: np.random.Generator, scenario: Scenario | None) -> FloatArray:
    """The ``(N, 2)`` table-plane vertex positions a reset lays the rope along.

    The scenario's initial shape when it has one (chained at exact segment lengths), else a
    library shape or a seeded random rope (``config.initial``) inside the workspace box.

    Raises:
        InvalidInputError: When the scenario's initial shape is not a ShapeGoal or leaves the table top.
        InputError: When no random rope fits the workspace.
    """
    rope = config.rope
    n, segment = rope.segments + 1, rope.segment_length
    if scenario is not None and scenario.initial is not None:
        if not isinstance(scenario.initial, ShapeGoal):
            raise InvalidInputError(f"scenario {scenario.name!r}: initial must be a ShapeGoal (a table-plane "
                                    f"path), got {type(scenario.initial).__name__}")
        shape = chain_along(as_path(scenario.initial.points, name="scenario.initial.points"), n, segment)
        table, (x, y) = config.table, config.camera.look_at
        lo = np.array([x - table.size_x / 2, y - table.size_y / 2])
        hi = np.array([x + table.size_x / 2, y + table.size_y / 2])
        if np.any(shape < lo) or np.any(shape > hi):
            raise InvalidInputError(f"scenario {scenario.name!r}: the initial rope leaves the table top "
                                    f"x {lo[0]:.3f}..{hi[0]:.3f}, y {lo[1]:.3f}..{hi[1]:.3f} m")
        return shape
    lo, hi = workspace_box(config)
    if config.initial == "library":
        library = target_library(cable_length=rope.length, workspace=config.workspace(),
                                 n_points=max(64, 4 * n), rng=rng, count=len(SHAPES),
                                 margin=config.workspace_margin)
        chosen = library[int(rng.integers(len(library)))]
        return chain_along(chosen.points, n, segment)
    return random_rope(rng, n=n, segment=segment, radius=rope.radius, lo=lo, hi=hi)


