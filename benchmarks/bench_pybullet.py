"""The PyBullet decision step next to a plain PyBullet script, and MuJoCo next to PyBullet for the same spec.

Groups (one report table each):

* ``pybullet_decision_step``: ``Pipeline.act`` of ``examples/dlo_reshape_pybullet.yaml`` (grasp
  target, release, pick and drop, go home, settle, observe, perceive, represent, reward) vs. a
  plain script with the ``pybullet`` API that does the same physics and the same render, then
  Otsu + skeleton + the 10x16 grid;
* ``backends``: MuJoCo (``examples/dlo_reshape_mujoco.yaml``) and PyBullet (the same spec with
  ``simulator.plugin: pybullet``) side by side: a decision step, one fixed pick-and-drop (the same
  world grasp and release points on both), and ``scene.observe()`` at 960x600 and 320x200; each
  PyBullet row's ratio is PyBullet / MuJoCo.

The framework's states are recorded once in setup (an oracle episode from the spec's first
evaluation scenario); every timed call restores the recorded state (``scene.restore_state``:
Bullet's ``saveState`` / ``restoreState``, bodies, velocities and contact caches) before it acts.
The plain script runs in its own DIRECT client, built by manipipe's ``build_world`` (the same
bodies and constraints) and restored from a ``.bullet`` file of the same state; it is given the
framework's decisions (grasp and release points and angles), its camera matrices and light, and
the rope's rod torques (``bending_torques``, a numpy function: part of the physics, the same on
both sides). From there it uses only ``pybullet``, numpy, OpenCV and scikit-image. Each
baseline's setup checks that it computes what the framework computes: bit-identical rope states
after each decision step, the same frames and masks, the same grid. What the plain script shares
with MuJoCo's (its loop, perception, the recorded world and the check) is in
``benchmarks/plain_rope_script.py``.
"""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from benchmarks import bench_mujoco
from benchmarks.common import Benchmark, Prepared
from benchmarks.plain_rope_script import (
    DECISION_STEPS,
    ROOT,
    SETTLE_TIME,
    SIZES,
    Constants,
    PlainRopeScript,
    World,
    decision_step_benchmarks,
    record_world,
    straight_line,
)
from manipipe.core.components.primitives import DropPrimitive, PickPrimitive
from manipipe.core.pipeline import Pipeline
from manipipe.core.types import FloatArray, Pose
from manipipe.plugins.simulators.pybullet.model import bending_torques, build_world, frames, import_pybullet
from manipipe.plugins.simulators.pybullet.simulator import PybulletScene, PybulletSimulator, Snapshot

PACKAGES = ("pybullet", "mujoco", "opencv-python-headless", "scikit-image")
"""Distributions whose versions the runner records for this module."""

p = import_pybullet()

SPEC_FILE = ROOT / "examples" / "dlo_reshape_pybullet.yaml"


@dataclass(frozen=True, kw_only=True)
class PybulletConstants(Constants):
    """The plain script's numbers, with the grasp constraint's force."""

    grasp_force: float


@dataclass(frozen=True)
class SavedState:
    """A recorded framework state, and a ``.bullet`` file of the same state for the plain script's client."""

    snapshot: Snapshot
    file: str


class PlainScript(PlainRopeScript[SavedState]):
    """The rope pick-and-drop loop written against the ``pybullet`` API only.

    The loop is :class:`~benchmarks.plain_rope_script.PlainRopeScript`'s; here the gripper is a
    world point-to-point constraint whose pivot moves one timestep at a time, and before every
    Bullet step the rod torques are applied from the bodies' state read after the previous one.
    """

    def __init__(self, scene: PybulletScene, constants: PybulletConstants, *, view: list[float],
                 projection: list[float], light: dict[str, Any]) -> None:
        super().__init__(constants)
        self.client = int(p.connect(p.DIRECT))
        atexit.register(self.close)
        self.world = build_world(scene.settings, scene.config, client=self.client)
        self.grasp_force = constants.grasp_force
        self.bodies = self.world.capsules.tolist()
        self.first, self.last = self.bodies[0], self.bodies[-1]
        self.h = self.world.half_length
        self.k, self.kt, self.kd = self.world.stiffness, self.world.twist_stiffness, self.world.joint_damping
        self.substeps = self.world.substeps
        self.tangent = scene.settings.bending_law == "tangent"
        self.home = np.array(self.world.home, dtype=np.float64)
        self.width, self.height = scene.config.camera.width, scene.config.camera.height
        self.view, self.projection, self.light = view, projection, light
        n = len(self.bodies)
        self.pos, self.quat = np.zeros((n, 3)), np.zeros((n, 4))
        self.vel, self.omega = np.zeros((n, 3)), np.zeros((n, 3))
        self.q = np.zeros(4)
        self.grasp_id: int | None = None

    def close(self) -> None:
        if self.client >= 0 and p.isConnected(physicsClientId=self.client):
            p.disconnect(physicsClientId=self.client)

    # -------------------------------------------------------------- state
    def restore(self, state: SavedState) -> None:
        self.release()
        p.restoreState(fileName=state.file, physicsClientId=self.client)
        self.q = np.array(state.snapshot.gripper, dtype=np.float64)
        self.read()

    def read(self) -> None:
        c = self.client
        for i, body in enumerate(self.bodies):
            self.pos[i], self.quat[i] = p.getBasePositionAndOrientation(body, physicsClientId=c)
            self.vel[i], self.omega[i] = p.getBaseVelocity(body, physicsClientId=c)

    def _ends(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        x, y, z, w = self.quat[:, 0], self.quat[:, 1], self.quat[:, 2], self.quat[:, 3]
        axes = np.column_stack([2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)])
        offset = self.h * axes
        spin = np.cross(self.omega, offset)
        return self.pos - offset, self.pos + offset, self.vel - spin, self.vel + spin

    def vertices(self) -> FloatArray:
        starts, ends, _, _ = self._ends()
        return np.vstack([starts[:1], 0.5 * (ends[:-1] + starts[1:]), ends[-1:]])

    def fastest(self) -> float:
        _, _, vs, ve = self._ends()
        v = np.vstack([vs[:1], 0.5 * (ve[:-1] + vs[1:]), ve[-1:]])
        return float(np.linalg.norm(v, axis=1).max())

    def step(self) -> None:
        c = self.client
        for _ in range(self.substeps):
            axes, directors = frames(self.quat)
            torques = bending_torques(axes, directors, self.omega, stiffness=self.k, twist_stiffness=self.kt,
                                      damping=self.kd, tangent=self.tangent)
            for body, torque in zip(self.bodies, torques.tolist(), strict=True):
                p.applyExternalTorque(body, -1, torque, p.WORLD_FRAME, physicsClientId=c)
            p.stepSimulation(physicsClientId=c)
            self.read()
        self.physics_steps += 1

    # -------------------------------------------------------------- gripper
    def holding(self) -> bool:
        return self.grasp_id is not None

    def waypoints(self, goal: FloatArray, goal_yaw: float) -> NDArray[np.float64]:
        """Rows ``(x, y, z, yaw)`` of the grasp pivot (see :func:`~benchmarks.plain_rope_script.straight_line`)."""
        start = self.q.copy()
        positions, yaws = straight_line(start[:3], float(start[3]), goal, goal_yaw, self.c)
        path = np.empty((len(yaws), 4))
        path[:, :3] = positions
        path[:, 3] = yaws
        return path

    def set_gripper(self, waypoint: NDArray[np.float64]) -> None:
        self.q = waypoint
        if self.grasp_id is not None:
            p.changeConstraint(self.grasp_id, jointChildPivot=waypoint[:3].tolist(), maxForce=self.grasp_force,
                               physicsClientId=self.client)

    def grasp(self) -> int | None:
        """Attach the rope vertex nearest the fingers with a world point-to-point constraint, if within reach."""
        distances = np.linalg.norm(self.vertices() - self.q[:3], axis=1)
        index = int(np.argmin(distances))
        if distances[index] > self.c.reach:
            return None
        n = len(self.bodies)
        pivot = [0.0, 0.0, -self.h if index < n else self.h]
        cid = p.createConstraint(self.bodies[min(index, n - 1)], -1, -1, -1, p.JOINT_POINT2POINT, [0.0, 0.0, 0.0],
                                 pivot, self.q[:3].tolist(), physicsClientId=self.client)
        p.changeConstraint(cid, maxForce=self.grasp_force, physicsClientId=self.client)
        self.grasp_id = int(cid)
        return index

    def release(self) -> None:
        if self.grasp_id is not None:
            p.removeConstraint(self.grasp_id, physicsClientId=self.client)
            self.grasp_id = None

    def go_home(self) -> None:
        self.q = np.array([*self.home, 0.0])

    # -------------------------------------------------------------- camera
    def observe(self) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
        """One TinyRenderer frame: RGB and the rope's pixels of the segmentation buffer."""
        _, _, rgba, _, seg = p.getCameraImage(self.width, self.height, self.view, self.projection,
                                              renderer=p.ER_TINY_RENDERER, physicsClientId=self.client,
                                              **self.light)
        rgb = np.ascontiguousarray(np.reshape(rgba, (self.height, self.width, 4))[..., :3], dtype=np.uint8)
        seg = np.reshape(seg, (self.height, self.width))
        return rgb, (seg >= self.first) & (seg <= self.last)


# -------------------------------------------------------------------------------------------- the world


class PybulletWorld(World[PybulletScene, SavedState, PlainScript]):
    """The spec's pipeline, its recorded steps (scene snapshots and ``.bullet`` files) and the plain script."""

    vertex_tolerance_m: ClassVar[float] = 1e-9

    def restore_framework(self, state: SavedState) -> None:
        self.scene.restore_state(state.snapshot)


_TMP = Path(tempfile.mkdtemp(prefix="manipipe-bench-pybullet-"))
atexit.register(shutil.rmtree, _TMP, True)


def _constants(scene: PybulletScene, pipeline: Pipeline) -> PybulletConstants:
    return PybulletConstants.of_framework(scene, pipeline, grasp_force=scene.settings.grasp_max_force)


def _plain_script(scene: PybulletScene, constants: Constants) -> PlainScript:
    assert isinstance(constants, PybulletConstants)
    renderer = scene._renderer
    light = dict(renderer._light)
    return PlainScript(scene, constants, view=list(renderer.view), projection=list(renderer.projection), light=light)


def _save_state(scene: PybulletScene, index: int) -> SavedState:
    path = str(_TMP / f"step{index}.bullet")
    p.saveBullet(path, physicsClientId=scene.client)
    return SavedState(snapshot=scene.save_state(), file=path)


@functools.cache
def world() -> PybulletWorld:
    """Build the spec's pipeline, record its oracle steps, build the plain script (once per process)."""
    return record_world(PybulletWorld, SPEC_FILE, PybulletScene, policy_stream="bench_pybullet",
                        save_state=_save_state, constants=_constants, plain=_plain_script)


# ------------------------------------------------------------------------------------- side by side


@dataclass
class Side:
    """One engine's scene of the shared spec at one image size, reset to the benchmark scenario."""

    scene: Any
    restore: Callable[[], None]


def _mujoco_side(width: int, height: int) -> Side:
    cam = bench_mujoco.camera_world(width, height)
    scene, state = cam.scene, cam.at_rest
    mujoco = bench_mujoco.mujoco

    def restore() -> None:
        mujoco.mj_setState(scene.model, scene.data, state, bench_mujoco.STATE_SPEC)
        scene.robot.open_gripper()
        scene.robot.go_home()

    return Side(scene=scene, restore=restore)


@functools.cache
def _pybullet_side(width: int, height: int) -> Side:
    w = world()
    if w.has_camera_size(width, height):
        scene, snapshot = w.scene, w.steps[0].before.snapshot
    else:
        scene = w.scene_with_camera(PybulletSimulator, width, height)
        snapshot = scene.save_state()
    return Side(scene=scene, restore=lambda: scene.restore_state(snapshot))


def _side(engine: str, width: int, height: int) -> Side:
    return _mujoco_side(width, height) if engine == "mujoco" else _pybullet_side(width, height)


def _shared_move() -> tuple[FloatArray, float, FloatArray, float]:
    """MuJoCo's first recorded decision (grasp and release points and angles): the pick-and-drop both engines run."""
    decision = bench_mujoco.world().steps[0].decision
    if decision.release is None:
        raise RuntimeError("the first recorded MuJoCo step has no release point")
    return decision.grasp, decision.grasp_yaw, decision.release, decision.release_yaw


def _act_setup(engine: str) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        del rng
        if engine == "mujoco":
            mw = bench_mujoco.world()
            return Prepared(mw.framework_sequence, {"actions": mw.check_decision_steps()["actions"]})
        w = world()
        return Prepared(w.framework_sequence, {"actions": w.check_decision_steps()["actions"]})

    return setup


def _pick_setup(engine: str) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        del rng
        width, height = SIZES[0]
        side = _side(engine, width, height)
        grasp, grasp_yaw, release, release_yaw = _shared_move()
        pick, drop = PickPrimitive({}), DropPrimitive({})
        scene = side.scene

        def pick_and_drop() -> str | None:
            side.restore()
            robot = scene.robot
            picked = pick.execute(robot=robot, target=Pose.from_xyz_yaw(*grasp, yaw=grasp_yaw), planner=None)
            if picked.success:
                drop.execute(robot=robot, target=Pose.from_xyz_yaw(*release, yaw=release_yaw), planner=None)
            robot.open_gripper()
            robot.go_home()
            scene.settle(max_time=SETTLE_TIME)
            attached = picked.info.get("attached")
            return None if attached is None else str(attached)

        held = pick_and_drop()
        if held is None:
            raise RuntimeError(f"{engine}: the shared pick-and-drop caught nothing")
        return Prepared(pick_and_drop, {"held": held, "grasp": np.round(grasp, 4).tolist(),
                                        "release": np.round(release, 4).tolist()})

    return setup


def _observe_setup(engine: str, width: int, height: int) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        del rng
        side = _side(engine, width, height)
        side.restore()
        observation = side.scene.observe()
        truth = observation.ground_truth
        assert truth is not None and truth.cable_mask is not None
        return Prepared(side.scene.observe, {"rope_px": int(truth.cable_mask.sum())})

    return setup


def _side_benchmarks() -> list[Benchmark]:
    out: list[Benchmark] = []
    width, height = SIZES[0]
    tag = f"{width}x{height}"
    for engine in ("mujoco", "pybullet"):
        other = None if engine == "mujoco" else "mujoco"
        out.append(Benchmark(
            name=f"backends_{engine}_act_{tag}", group="backends", setup=_act_setup(engine),
            params={"engine": engine, "steps": DECISION_STEPS, "policy": "oracle"}, batch=DECISION_STEPS,
            baseline=None if other is None else f"backends_{other}_act_{tag}", throughput_items=1.0,
            throughput_unit="steps/s",
            description=f"{engine}: Pipeline.act per decision step (its own 3 recorded oracle steps of the same "
                        "scenario)",
        ))
    for engine in ("mujoco", "pybullet"):
        out.append(Benchmark(
            name=f"backends_{engine}_pick_and_drop", group="backends", setup=_pick_setup(engine),
            params={"engine": engine, "move": "MuJoCo's first oracle decision"},
            baseline=None if engine == "mujoco" else "backends_mujoco_pick_and_drop", throughput_items=1.0,
            throughput_unit="picks/s",
            description=f"{engine}: the pick and drop primitives at the same world points, go_home, "
                        "settle(max_time=2), from the same reset",
        ))
    for width, height in SIZES:
        tag = f"{width}x{height}"
        for engine in ("mujoco", "pybullet"):
            out.append(Benchmark(
                name=f"backends_{engine}_observe_{tag}", group="backends",
                setup=_observe_setup(engine, width, height), params={"engine": engine, "width": width,
                                                                     "height": height},
                baseline=None if engine == "mujoco" else f"backends_mujoco_observe_{tag}", throughput_items=1.0,
                throughput_unit="frames/s",
                description=f"{engine}: scene.observe() (RGB frame, rope mask, ground truth)"
                            + (" - two renders (RGB, segmentation)" if engine == "mujoco"
                               else " - one TinyRenderer call (RGB and segmentation buffer)"),
            ))
    return out


def benchmarks() -> list[Benchmark]:
    """Every benchmark of this module, grouped, each baseline next to what it is compared with."""
    decision = decision_step_benchmarks(
        "pybullet", SPEC_FILE, world, where=" on PyBullet",
        plain_work="the same constraint pivots, rod torques, step counts, settle and render")
    return [*decision, *_side_benchmarks()]
