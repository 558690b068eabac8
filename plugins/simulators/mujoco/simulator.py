"""The MuJoCo simulator and its live ``rope_on_table`` scene.

A scene holds one compiled model (appearance drawn from the scene seed), its ``MjData``, the
floating gripper and a lazily created offscreen renderer. ``reset`` lays the rope along the
scenario's initial shape (or a seeded random or library shape) a few millimetres above the table
and settles it; ``observe`` renders the overhead camera and the ground-truth rope mask.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from manipipe.core.camera import CameraModel
from manipipe.core.config import ComponentConfig
from manipipe.core.dlo.path import as_path
from manipipe.core.dlo.targets import SHAPES, target_library
from manipipe.core.errors import InputError, InvalidInputError, ManipipeError
from manipipe.core.interfaces.simulator import Scene, SceneConfig, Simulator
from manipipe.core.scenes.rope_on_table import RopeOnTableConfig
from manipipe.core.types import (
    CameraImage,
    FloatArray,
    GoalContext,
    GroundTruth,
    Observation,
    Scenario,
    SceneHealth,
    ShapeGoal,
)
from manipipe.core.validation import integer

from .config import MujocoConfig
from .gripper import MujocoFloatingGripper
from .model import CAMERA, GRIPPER_GROUP, RopeModel, build_model
from .rendering import OffscreenRenderer, import_mujoco

__all__ = ["MujocoRopeScene", "MujocoSimulator", "chain_along", "random_rope"]

mujoco = import_mujoco()

_DROP_GAP = 0.002
"""Initial clearance (m) between the rope and the table (or the strand below it)."""

_LAYER = 2.2
"""Vertical spacing of stacked strands at a crossing, in rope radii."""

_RANDOM_TRIES = 200
_WARNINGS = ("mjWARN_BADQACC", "mjWARN_BADQPOS", "mjWARN_BADQVEL")


# ----------------------------------------------------------------------------- initial shapes
def chain_along(points: FloatArray, n: int, segment: float) -> FloatArray:
    """``n`` points along a polyline whose consecutive straight-line distances are exactly ``segment``.

    Starts at the first point; a path too short for the chain is continued along its last direction.
    """
    path = as_path(points)
    out = np.empty((n, 2))
    out[0] = cur = path[0].copy()
    j, t = 0, 0.0
    tail = path[-1] - path[-2]
    for k in range(1, n):
        found = False
        while j < len(path) - 1:
            a, d = path[j], path[j + 1] - path[j]
            aa = float(d @ d)
            if aa > 0.0:
                f = a - cur
                bb, cc = 2.0 * float(f @ d), float(f @ f) - segment * segment
                disc = bb * bb - 4.0 * aa * cc
                if disc >= 0.0:
                    u = (-bb + math.sqrt(disc)) / (2.0 * aa)
                    if t - 1e-12 <= u <= 1.0:
                        cur, t, found = a + u * d, u, True
                        break
            j, t = j + 1, 0.0
        if not found:
            direction = out[k - 1] - out[k - 2] if k >= 2 else tail
            norm = float(np.linalg.norm(direction))
            if norm <= 0.0:
                direction, norm = np.array([1.0, 0.0]), 1.0
            cur = cur + segment * direction / norm
        out[k] = cur
    return out


def _dense(points: FloatArray, spacing: float) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """Points every ``spacing`` (or closer) along a polyline, their arc lengths and segment indices."""
    pts, arcs, segs = [points[:1]], [np.zeros(1)], [np.zeros(1, dtype=np.int64)]
    s0 = 0.0
    for i in range(len(points) - 1):
        a, b = points[i], points[i + 1]
        length = float(np.linalg.norm(b - a))
        count = max(1, math.ceil(length / spacing))
        u = np.arange(1, count + 1) / count
        pts.append(a + u[:, None] * (b - a))
        arcs.append(s0 + u * length)
        segs.append(np.full(count, i, dtype=np.int64))
        s0 += length
    return np.concatenate(pts), np.concatenate(arcs), np.concatenate(segs)


def _crossing_pairs(points: FloatArray, radius: float) -> tuple[FloatArray, NDArray[np.bool_], FloatArray,
                                                                 NDArray[np.int64]]:
    """Dense samples, a mask of sample pairs closer than a strand's width that are not neighbours along the rope."""
    dense, arcs, segs = _dense(points, 0.5 * radius)
    gap = np.linalg.norm(dense[:, None, :] - dense[None, :, :], axis=2)
    along = np.abs(arcs[:, None] - arcs[None, :])
    close = (gap < _LAYER * radius) & (along > 2.0 * _LAYER * radius)
    return dense, close, arcs, segs


def _self_crossing(points: FloatArray, radius: float) -> bool:
    return bool(np.any(_crossing_pairs(points, radius)[1]))


def _layers(points: FloatArray, radius: float) -> NDArray[np.int64]:
    """Per vertex, how many strands lie under it where the rope crosses itself (0 where it does not)."""
    _, close, arcs, segs = _crossing_pairs(points, radius)
    layer = np.zeros(len(arcs), dtype=np.int64)
    for p in range(len(arcs)):
        below = np.flatnonzero(close[p] & (arcs < arcs[p]))
        if below.size:
            layer[p] = int(layer[below].max()) + 1
    vertex = np.zeros(len(points), dtype=np.int64)
    for q in np.flatnonzero(layer):
        p = int(q)
        s = int(segs[p])
        vertex[s] = max(vertex[s], layer[p])
        vertex[s + 1] = max(vertex[s + 1], layer[p])
    return vertex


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
        if np.all(extent <= room) and not _self_crossing(shape, radius):
            offset = lo - low + rng.uniform(0.0, 1.0, size=2) * (room - extent)
            return np.asarray(shape + offset, dtype=np.float64)
        amplitude *= 0.9
    raise InputError(f"cannot lay a {segment * (n - 1):.3f} m rope inside the workspace {lo.tolist()}..{hi.tolist()}; "
                     "use a shorter rope, a smaller workspace_margin or a wider camera view")


# ----------------------------------------------------------------------------- the scene
class MujocoRopeScene(Scene):
    """A live MuJoCo ``rope_on_table`` scene: flex rope, table, overhead camera and floating gripper.

    Args:
        config: the backend-neutral scene.
        settings: the simulator's numerics (timestep, solver, renderer backend, ...).
        seed: seeds the appearance (texture, distractors).
    """

    config: RopeOnTableConfig

    def __init__(self, config: RopeOnTableConfig, *, settings: MujocoConfig, seed: int) -> None:
        self.config = config
        self.settings = settings
        self.seed = integer("seed", seed, minimum=0)
        self.rope_model: RopeModel = build_model(settings, config, seed=self.seed)
        self.model: Any = self.rope_model.model
        self.data: Any = mujoco.MjData(self.model)
        self.camera: CameraModel = config.camera_model()
        self._gripper = MujocoFloatingGripper(self)
        self._renderer: OffscreenRenderer | None = None
        self._closed = False
        self._centre = np.array([*config.camera.look_at, config.table.height])
        self._warnings = [int(getattr(mujoco.mjtWarning, name)) for name in _WARNINGS]
        mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------ state access
    @property
    def robot(self) -> MujocoFloatingGripper:
        """The floating gripper."""
        return self._gripper

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._closed

    def vertices(self) -> FloatArray:
        """``(N, 3)`` world positions of the rope's vertices (from the current ``qpos``)."""
        rm = self.rope_model
        return np.asarray(rm.vertex_origin + self.data.qpos[rm.vertex_qpos], dtype=np.float64)

    def vertex_speeds(self) -> FloatArray:
        """``(N,)`` speeds (m/s) of the rope's vertices."""
        return np.asarray(np.linalg.norm(self.data.qvel[self.rope_model.vertex_dofs], axis=1), dtype=np.float64)

    def step(self, count: int = 1) -> None:
        """Advance physics by ``count`` timesteps."""
        mujoco.mj_step(self.model, self.data, count)

    def _check_open(self) -> None:
        if self._closed:
            raise ManipipeError("the MuJoCo scene is closed; create a new one with Simulator.create_scene")

    # ------------------------------------------------------------------ reset
    def _workspace_box(self) -> tuple[FloatArray, FloatArray]:
        x0, x1, y0, y1 = self.config.workspace()
        margin = self.config.workspace_margin
        lo, hi = np.array([x0 + margin, y0 + margin]), np.array([x1 - margin, y1 - margin])
        if not np.all(lo < hi):
            raise InputError(f"workspace_margin {margin} leaves no room inside the camera's view "
                             f"{self.config.workspace()}")
        return lo, hi

    def initial_shape(self, rng: np.random.Generator, scenario: Scenario | None) -> FloatArray:
        """The ``(N, 2)`` table-plane vertex positions a reset lays the rope along."""
        rope = self.config.rope
        n, segment = rope.segments + 1, rope.segment_length
        if scenario is not None and scenario.initial is not None:
            if not isinstance(scenario.initial, ShapeGoal):
                raise InvalidInputError(f"scenario {scenario.name!r}: initial must be a ShapeGoal (a table-plane "
                                        f"path), got {type(scenario.initial).__name__}")
            shape = chain_along(as_path(scenario.initial.points, name="scenario.initial.points"), n, segment)
            table, (x, y) = self.config.table, self.config.camera.look_at
            lo = np.array([x - table.size_x / 2, y - table.size_y / 2])
            hi = np.array([x + table.size_x / 2, y + table.size_y / 2])
            if np.any(shape < lo) or np.any(shape > hi):
                raise InvalidInputError(f"scenario {scenario.name!r}: the initial rope leaves the table top "
                                        f"x {lo[0]:.3f}..{hi[0]:.3f}, y {lo[1]:.3f}..{hi[1]:.3f} m")
            return shape
        lo, hi = self._workspace_box()
        if self.config.initial == "library":
            library = target_library(rope_length=rope.length, workspace=self.config.workspace(),
                                     n_points=max(64, 4 * n), rng=rng, count=len(SHAPES),
                                     margin=self.config.workspace_margin)
            chosen = library[int(rng.integers(len(library)))]
            return chain_along(chosen.points, n, segment)
        return random_rope(rng, n=n, segment=segment, radius=rope.radius, lo=lo, hi=hi)

    def reset(self, *, seed: int, scenario: Scenario | None = None) -> Observation:
        """Lay the rope along the scenario's initial shape (seeded random without one), settle and observe."""
        self._check_open()
        rng = np.random.default_rng(integer("seed", seed, minimum=0))
        shape = self.initial_shape(rng, scenario)
        rm, model, data = self.rope_model, self.model, self.data
        mujoco.mj_resetData(model, data)
        self._gripper.open_gripper()
        model.eq_obj2id[rm.grasp_eq] = 0
        data.mocap_pos[rm.gripper_mocap] = rm.home
        data.mocap_quat[rm.gripper_mocap] = (1.0, 0.0, 0.0, 0.0)
        radius = self.config.rope.radius
        z = np.full(len(shape), self.config.table.height + radius + _DROP_GAP)
        if self.settings.self_collision:
            z = z + _LAYER * radius * _layers(shape, radius)
        data.qpos[rm.vertex_qpos] = np.column_stack([shape, z]) - rm.vertex_origin
        mujoco.mj_forward(model, data)
        self.settle(max_time=self.config.settle.max_time)
        return self.observe()

    # ------------------------------------------------------------------ physics
    def settle(self, *, max_time: float) -> float:
        """Step until every vertex is slower than ``settle.velocity`` for ``settle.hold`` s, or ``max_time`` passes.

        Returns:
            The simulated seconds stepped (none when the state is already broken; stops early when it breaks).
        """
        self._check_open()
        if not (isinstance(max_time, int | float) and math.isfinite(max_time) and max_time >= 0.0):
            raise InvalidInputError(f"max_time: expected a finite number >= 0, got {max_time!r}")
        if self.fault() is not None:
            return 0.0
        dt = self.settings.timestep
        limit = math.ceil(max_time / dt - 1e-9)
        hold = max(1, math.ceil(self.config.settle.hold / dt - 1e-9))
        threshold = self.config.settle.velocity
        interval = self.settings.health_interval
        still = 0
        for k in range(1, limit + 1):
            self.step()
            fastest = float(self.vertex_speeds().max())
            if not math.isfinite(fastest):
                return k * dt
            still = still + 1 if fastest < threshold else 0
            if still >= hold:
                return k * dt
            if k % interval == 0 and self.fault() is not None:
                return k * dt
        return limit * dt

    def fault(self) -> str | None:
        """Why the state is broken, or None when it is sound (see :meth:`health`)."""
        data, health = self.data, self.config.health
        if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
            return "the state has NaN or infinite values"
        for name, code in zip(_WARNINGS, self._warnings, strict=True):
            if int(data.warning[code].number) > 0:
                return f"MuJoCo raised {name} (the solver diverged)"
        speeds = self.vertex_speeds()
        fastest = int(np.argmax(speeds))
        if speeds[fastest] > health.max_speed:
            return f"rope vertex {fastest} moves at {speeds[fastest]:.3g} m/s (limit {health.max_speed:g})"
        vertices = self.vertices()
        stretch = np.linalg.norm(np.diff(vertices, axis=0), axis=1) / self.config.rope.segment_length
        worst = int(np.argmax(stretch))
        if stretch[worst] > health.max_stretch:
            return (f"rope segment {worst} is stretched to {stretch[worst]:.3g} x its rest length "
                    f"(limit {health.max_stretch:g})")
        distance = np.linalg.norm(vertices - self._centre, axis=1)
        farthest = int(np.argmax(distance))
        if distance[farthest] > health.max_distance:
            return (f"rope vertex {farthest} is {distance[farthest]:.3g} m from the table centre "
                    f"(limit {health.max_distance:g})")
        return None

    def health(self) -> SceneHealth:
        """NaN, a solver divergence warning, a too-fast vertex, a stretched segment or a runaway vertex is a fault."""
        reason = self.fault()
        return SceneHealth(ok=reason is None, reason=reason or "")

    # ------------------------------------------------------------------ sensing
    def _ensure_renderer(self) -> OffscreenRenderer:
        if self._renderer is None:
            self._renderer = OffscreenRenderer(
                self.model, width=self.config.camera.width, height=self.config.camera.height, camera=CAMERA,
                backend=self.settings.render_backend, shadows=self.config.lighting.shadows,
                hidden_groups=(GRIPPER_GROUP,))
        return self._renderer

    def render_mask(self) -> NDArray[np.bool_]:
        """The ground-truth rope mask of the camera (segmentation render of the rope's flex)."""
        self._check_open()
        mujoco.mj_forward(self.model, self.data)
        return self._ensure_renderer().mask(self.data, objtype=int(mujoco.mjtObj.mjOBJ_FLEX),
                                            objid=self.rope_model.flex_id)

    def observe(self) -> Observation:
        """The overhead RGB frame, the rope's vertices and its segmentation mask (the gripper is never drawn)."""
        self._check_open()
        renderer = self._ensure_renderer()
        mujoco.mj_forward(self.model, self.data)
        rgb = renderer.rgb(self.data)
        mask = renderer.mask(self.data, objtype=int(mujoco.mjtObj.mjOBJ_FLEX), objid=self.rope_model.flex_id)
        attached = self._gripper.attached
        truth = GroundTruth(
            rope_vertices=self.vertices(),
            rope_mask=mask,
            extras={
                "attached": None if attached is None else f"rope_{attached}",
                "gripper": self._gripper.joint_positions(),
                "vertex_speeds": self.vertex_speeds(),
            },
        )
        return Observation(images={CAMERA: CameraImage(rgb=rgb, camera=self.camera)}, ground_truth=truth,
                           table_height=self.config.table.height, time=float(self.data.time))

    def goal_context(self) -> GoalContext:
        """The rope length, the table area in view, the camera and the table height."""
        return GoalContext(rope_length=self.config.rope.length, workspace=self.config.workspace(),
                           camera=self.camera, table_height=self.config.table.height)

    def close(self) -> None:
        """Free the renderer; calling it again does nothing."""
        if self._closed:
            return
        self._closed = True
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class MujocoSimulator(Simulator):
    """MuJoCo 4 backend: a 1D-flexcomp rope on a table, an overhead camera and a mocap floating gripper.

    Builds :class:`MujocoRopeScene` s from ``rope_on_table`` scene configs; renders offscreen on the
    CPU (EGL or OSMesa, shadows off) and gives the ground-truth rope mask from a segmentation render.
    """

    Config = MujocoConfig
    config: MujocoConfig

    def __init__(self, config: ComponentConfig | Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        self._scenes: weakref.WeakSet[MujocoRopeScene] = weakref.WeakSet()

    def _create_scene(self, config: SceneConfig | None, *, seed: int) -> MujocoRopeScene:
        if self.closed:
            raise ManipipeError("the MuJoCo simulator is closed")
        scene_config = self.config.scene if config is None else config
        if not isinstance(scene_config, RopeOnTableConfig):
            raise InputError(f"the mujoco simulator builds 'rope_on_table' scenes, got "
                             f"{getattr(scene_config, 'kind', type(scene_config).__name__)!r}")
        scene = MujocoRopeScene(scene_config, settings=self.config, seed=seed)
        self._scenes.add(scene)
        return scene

    def _close(self) -> None:
        for scene in list(self._scenes):
            scene.close()
