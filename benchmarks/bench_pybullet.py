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
after each decision step, the same frames and masks, the same grid.
"""

from __future__ import annotations

import atexit
import functools
import math
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from skimage.morphology import skeletonize

from benchmarks import bench_mujoco
from benchmarks.common import Benchmark, Prepared
from manipipe.core.components.primitives import DropPrimitive, PickPrimitive
from manipipe.core.pipeline import SETTLE_TIME, Pipeline
from manipipe.core.protocols import evaluation_scenarios
from manipipe.core.seeding import spawn_rng, spawn_seed
from manipipe.core.spec import load_spec
from manipipe.core.types import Pose, RopeState, Scenario
from manipipe.plugins.simulators.pybullet.model import bending_torques, build_world, frames, import_pybullet
from manipipe.plugins.simulators.pybullet.simulator import PybulletRopeScene, PybulletSimulator, Snapshot

PACKAGES = ("pybullet", "mujoco", "opencv-python-headless", "scikit-image")
"""Distributions whose versions the runner records for this module."""

p = import_pybullet()

ROOT = Path(__file__).resolve().parents[1]
SPEC_FILE = ROOT / "examples" / "dlo_reshape_pybullet.yaml"
SIZES: tuple[tuple[int, int], ...] = ((960, 600), (320, 200))
"""Image sizes ``(width, height)``: the spec's camera and a small one; both divide into the 10x16 grid."""

SCENARIO_INDEX = 0
DECISION_STEPS = 3
"""Oracle decision steps recorded from the scenario's reset; one timed call runs all of them (``batch``)."""

FloatArray = NDArray[np.float64]


def _yaw_quat(yaw: float) -> FloatArray:
    half = 0.5 * yaw
    return np.array([np.cos(half), 0.0, 0.0, np.sin(half)])


def _quat_yaw(quat: FloatArray) -> float:
    w, x, y, z = (float(c) for c in quat)
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def _wrap(angle: float) -> float:
    return float((angle + math.pi) % (2.0 * math.pi) - math.pi)


@dataclass(frozen=True)
class Decision:
    """What the plain script is told to do in one decision step (the framework's grasp and release)."""

    grasp: FloatArray
    grasp_yaw: float
    release: FloatArray | None
    release_yaw: float


@dataclass(frozen=True)
class Constants:
    """The numbers the plain script needs, read from the spec's resolved configs at build time."""

    timestep: float
    speed: float
    yaw_speed: float
    reach: float
    approach: float
    clearance: float
    settle_velocity: float
    settle_hold: int
    settle_time: float
    grasp_force: float
    rows: int
    cols: int
    grid_threshold: float
    blur: int
    open_kernel: int
    close_kernel: int


@dataclass
class PlainFrame:
    """What the plain script sees after a decision step."""

    rgb: NDArray[np.uint8]
    mask: NDArray[np.bool_]
    rope: NDArray[np.bool_]
    grid: NDArray[np.uint8]


def _ellipse(size: int) -> NDArray[np.uint8]:
    return np.asarray(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)), dtype=np.uint8)


class PlainScript:
    """The rope pick-and-drop loop written against the ``pybullet`` API only.

    It mirrors the framework's physics step for step, shortcuts included: the gripper is a world
    point-to-point constraint whose pivot moves one timestep at a time at ``gripper.speed`` (and
    ``yaw_speed``); before every Bullet step the rod torques are applied from the bodies' state
    read after the previous one; while it holds nothing, a move stops being stepped once every
    rope vertex has been slower than the settle velocity for the hold time; going home holding
    nothing is a jump; the settle stops after the same hold, or after ``SETTLE_TIME``. What it
    leaves out: health checks, result objects, validation, the ordered key-point path.
    """

    def __init__(self, scene: PybulletRopeScene, constants: Constants, *, view: list[float],
                 projection: list[float], light: dict[str, Any]) -> None:
        self.client = int(p.connect(p.DIRECT))
        atexit.register(self.close)
        self.world = build_world(scene.settings, scene.config, seed=scene.seed, client=self.client)
        self.c = constants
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
        self.open_k = _ellipse(constants.open_kernel)
        self.close_k = _ellipse(constants.close_kernel)
        self.physics_steps = 0

    def close(self) -> None:
        if self.client >= 0 and p.isConnected(physicsClientId=self.client):
            p.disconnect(physicsClientId=self.client)

    # -------------------------------------------------------------- state
    def restore(self, path: str, gripper: FloatArray) -> None:
        if self.grasp_id is not None:
            p.removeConstraint(self.grasp_id, physicsClientId=self.client)
            self.grasp_id = None
        p.restoreState(fileName=path, physicsClientId=self.client)
        self.q = np.array(gripper, dtype=np.float64)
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
    def _set(self, q: FloatArray) -> None:
        self.q = q
        if self.grasp_id is not None:
            p.changeConstraint(self.grasp_id, jointChildPivot=q[:3].tolist(), maxForce=self.c.grasp_force,
                               physicsClientId=self.client)

    def move(self, goal_xyz: FloatArray, goal_yaw: float) -> None:
        """A straight move at the gripper's speed, stepping physics every timestep (see the class doc)."""
        c = self.c
        goal = np.array([*goal_xyz, _wrap(_quat_yaw(_yaw_quat(goal_yaw)))])
        start = self.q.copy()
        delta = goal[:3] - start[:3]
        turn = _wrap(float(goal[3]) - float(start[3]))
        duration = max(float(np.linalg.norm(delta)) / c.speed, abs(turn) / c.yaw_speed)
        steps = max(1, math.ceil(duration / c.timestep - 1e-9))
        s = np.arange(steps + 1) / steps
        path = np.empty((steps + 1, 4))
        path[:, :3] = start[:3] + s[:, None] * delta
        path[:, 3] = (float(start[3]) + s * turn + math.pi) % (2.0 * math.pi) - math.pi
        holding = self.grasp_id is not None
        still = 0
        for k in range(1, steps + 1):
            if not holding and still >= c.settle_hold:
                self._set(path[-1])
                break
            self._set(path[k])
            self.step()
            if not holding:
                still = still + 1 if self.fastest() < c.settle_velocity else 0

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
        p.changeConstraint(cid, maxForce=self.c.grasp_force, physicsClientId=self.client)
        self.grasp_id = int(cid)
        return index

    def release(self) -> None:
        if self.grasp_id is not None:
            p.removeConstraint(self.grasp_id, physicsClientId=self.client)
            self.grasp_id = None

    def settle(self) -> None:
        c = self.c
        still = 0
        for _ in range(math.ceil(c.settle_time / c.timestep - 1e-9)):
            self.step()
            fastest = self.fastest()
            if not math.isfinite(fastest):
                return
            still = still + 1 if fastest < c.settle_velocity else 0
            if still >= c.settle_hold:
                return

    def pick_and_drop(self, decision: Decision) -> int | None:
        """Approach at z* + approach, descend, attach, lift; carry, lower, release, retreat; home; settle."""
        c = self.c
        above, low = np.array([0.0, 0.0, c.approach]), np.array([0.0, 0.0, c.clearance])
        self.release()
        self.move(decision.grasp + above, decision.grasp_yaw)
        self.move(decision.grasp + low, decision.grasp_yaw)
        held = self.grasp()
        self.move(decision.grasp + above, decision.grasp_yaw)
        if held is not None and decision.release is not None:
            self.move(decision.release + above, decision.release_yaw)
            self.move(decision.release + low, decision.release_yaw)
            self.release()
            self.move(decision.release + above, decision.release_yaw)
        self.release()
        self.q = np.array([*self.home, 0.0])
        self.settle()
        return held

    # -------------------------------------------------------------- camera and perception
    def observe(self) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
        """One TinyRenderer frame: RGB and the rope's pixels of the segmentation buffer."""
        _, _, rgba, _, seg = p.getCameraImage(self.width, self.height, self.view, self.projection,
                                              renderer=p.ER_TINY_RENDERER, physicsClientId=self.client,
                                              **self.light)
        rgb = np.ascontiguousarray(np.reshape(rgba, (self.height, self.width, 4))[..., :3], dtype=np.uint8)
        seg = np.reshape(seg, (self.height, self.width))
        return rgb, (seg >= self.first) & (seg <= self.last)

    def perceive(self, rgb: NDArray[np.uint8]) -> tuple[NDArray[np.bool_], NDArray[np.uint8]]:
        """Grey, blur, inverse Otsu, open, close, largest component, skeleton, grid (no ordering, no checks)."""
        c = self.c
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        gray = cv2.GaussianBlur(gray, (c.blur, c.blur), 0)
        _, fg = cv2.threshold(gray, 0, 1, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU)
        fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, self.open_k)
        fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, self.close_k)
        n_labels, labels, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
        rope = labels == 1 + int(np.argmax(stats[1:n_labels, cv2.CC_STAT_AREA]))
        skeletonize(rope)  # type: ignore[no-untyped-call]
        h, w = rope.shape
        grid = (rope.reshape(c.rows, h // c.rows, c.cols, w // c.cols).mean(axis=(1, 3))
                >= c.grid_threshold).astype(np.uint8)
        return rope, grid

    def decision_step(self, decision: Decision) -> PlainFrame:
        """Pick and drop, settle, observe, perceive."""
        self.pick_and_drop(decision)
        rgb, mask = self.observe()
        rope, grid = self.perceive(rgb)
        return PlainFrame(rgb=rgb, mask=mask, rope=rope, grid=grid)


# -------------------------------------------------------------------------------------------- the world


@dataclass
class Step:
    """One recorded framework decision step."""

    state: RopeState
    action: int
    before: Snapshot
    file: str
    """A ``.bullet`` file of the same state, for the plain script's client."""
    decision: Decision
    vertices: FloatArray
    sim_time: float


@dataclass
class World:
    """The framework pipeline of the spec, its recorded oracle steps and the plain script."""

    pipeline: Pipeline
    scene: PybulletRopeScene
    scenario: Scenario
    steps: list[Step]
    constants: Constants
    plain: PlainScript
    check: dict[str, Any] = field(default_factory=dict)


_TMP = Path(tempfile.mkdtemp(prefix="manipipe-bench-pybullet-"))
atexit.register(shutil.rmtree, _TMP, True)


def _constants(scene: PybulletRopeScene, pipeline: Pipeline) -> Constants:
    settings, config = scene.settings, scene.config
    pick = pipeline.primitives["pick"].config
    drop = pipeline.primitives["drop"].config
    if (pick.approach_height, pick.clearance) != (drop.approach_height, drop.clearance):
        raise RuntimeError("the plain script assumes pick and drop share approach height and clearance")
    representation = pipeline.resolved.configs["representation"]
    perception = pipeline.resolved.configs["perception"]
    if perception.method != "otsu" or perception.polarity != "dark" or perception.keep != "largest":
        raise RuntimeError("the plain script implements dark-rope Otsu keeping the largest component only")
    dt = settings.timestep
    return Constants(
        timestep=dt, speed=config.gripper.speed, yaw_speed=settings.yaw_speed, reach=config.gripper.reach,
        approach=pick.approach_height, clearance=pick.clearance, settle_velocity=config.settle.velocity,
        settle_hold=max(1, math.ceil(config.settle.hold / dt - 1e-9)), settle_time=SETTLE_TIME,
        grasp_force=settings.grasp_max_force, rows=representation.rows, cols=representation.cols,
        grid_threshold=representation.grid_threshold, blur=perception.blur_kernel,
        open_kernel=perception.open_kernel, close_kernel=perception.close_kernel,
    )


def _decision(pipeline: Pipeline, state: RopeState, action: int) -> Decision:
    grasp = pipeline.representation.grasp_target(state, action)
    release = pipeline.release_rule.release(state=state, grasp=grasp)
    if grasp.world is None:
        raise RuntimeError(f"action {action} has no grasp point")
    return Decision(grasp=np.array(grasp.world, dtype=np.float64), grasp_yaw=float(grasp.angle),
                    release=None if release.world is None else np.array(release.world, dtype=np.float64),
                    release_yaw=float(grasp.angle + release.rotation))


def _plain_script(scene: PybulletRopeScene, constants: Constants) -> PlainScript:
    renderer = scene._renderer
    light = dict(renderer._light)
    return PlainScript(scene, constants, view=list(renderer.view), projection=list(renderer.projection), light=light)


def _snapshot(scene: PybulletRopeScene, name: str) -> tuple[Snapshot, str]:
    path = str(_TMP / f"{name}.bullet")
    p.saveBullet(path, physicsClientId=scene.client)
    return scene.save_state(), path


@functools.cache
def world() -> World:
    """Build the spec's pipeline, record its oracle steps, build the plain script (once per process)."""
    resolved = load_spec(SPEC_FILE)
    pipeline = Pipeline(resolved)
    scenario = evaluation_scenarios(pipeline, resolved.spec.evaluate)[SCENARIO_INDEX]
    _, _, state = pipeline.reset(scenario)
    scene = pipeline.scene
    if not isinstance(scene, PybulletRopeScene) or not isinstance(state, RopeState):
        raise RuntimeError("the spec should build a PyBullet rope scene and RopeStates")
    rng = spawn_rng(resolved.spec.seed, "bench_pybullet", "policy")
    steps: list[Step] = []
    for index in range(DECISION_STEPS):
        action = pipeline.policy.act(state, rng=rng, explore=False)
        before, path = _snapshot(scene, f"step{index}")
        decision = _decision(pipeline, state, action)
        _, _, next_state, record = pipeline.act(state, action, scenario.goal, step=index)
        if record.fault is not None or record.void_grasp or record.perception_failed:
            raise RuntimeError(f"recorded step {index} is not a clean pick and drop: {record.to_json()}")
        assert isinstance(next_state, RopeState)
        steps.append(Step(state=state, action=action, before=before, file=path, decision=decision,
                          vertices=scene.vertices(), sim_time=record.sim_time))
        state = next_state
    constants = _constants(scene, pipeline)
    return World(pipeline=pipeline, scene=scene, scenario=scenario, steps=steps, constants=constants,
                 plain=_plain_script(scene, constants))


def framework_sequence(w: World) -> None:
    """The recorded decision steps through ``Pipeline.act``, each from its recorded state."""
    for index, step in enumerate(w.steps):
        w.scene.restore_state(step.before)
        w.pipeline.act(step.state, step.action, w.scenario.goal, step=index)


def plain_sequence(w: World) -> None:
    """The same decision steps through the plain script, each from the same recorded state."""
    for step in w.steps:
        w.plain.restore(step.file, step.before.gripper)
        w.plain.decision_step(step.decision)


def check_decision_steps(w: World) -> dict[str, Any]:
    """Run every recorded step on both sides from its recorded state and compare (once per process).

    Raises:
        RuntimeError: when the framework does not repeat its own continuous run, or the plain
            script's rope state, frame, mask or grid differ from the framework's.
    """
    if w.check:
        return w.check
    worst_repeat = worst_plain = 0.0
    physics_steps = []
    for index, step in enumerate(w.steps):
        w.scene.restore_state(step.before)
        observation, _, next_state, _ = w.pipeline.act(step.state, step.action, w.scenario.goal, step=index)
        assert isinstance(next_state, RopeState)
        framework = w.scene.vertices()
        worst_repeat = max(worst_repeat, float(np.abs(framework - step.vertices).max()))
        w.plain.restore(step.file, step.before.gripper)
        w.plain.physics_steps = 0
        frame = w.plain.decision_step(step.decision)
        physics_steps.append(w.plain.physics_steps)
        worst_plain = max(worst_plain, float(np.abs(w.plain.vertices() - framework).max()))
        truth = observation.ground_truth
        assert truth is not None and truth.rope_mask is not None and next_state.current_mask is not None
        problems = []
        if not np.array_equal(frame.rgb, observation.image().rgb):
            problems.append("RGB frames differ")
        if not np.array_equal(frame.mask, truth.rope_mask):
            problems.append("segmentation masks differ")
        if not np.array_equal(frame.rope, next_state.current_mask):
            problems.append("perceived rope masks differ")
        if not np.array_equal(frame.grid, next_state.current_grid):
            problems.append("grids differ")
        if problems:
            raise RuntimeError(f"decision step {index}: the plain script disagrees with the framework: "
                               + "; ".join(problems))
    if worst_repeat > 0.0 or worst_plain > 1e-9:
        raise RuntimeError(f"rope vertices differ: restored framework vs its continuous run {worst_repeat:.3g} m, "
                           f"plain vs framework {worst_plain:.3g} m")
    w.check = {
        "decision_steps": len(w.steps),
        "actions": [s.action for s in w.steps],
        "physics_steps": physics_steps,
        "sim_time_s": [round(s.sim_time, 3) for s in w.steps],
        "max_vertex_diff_m": worst_plain,
        "frames_masks_grids_equal": True,
    }
    return w.check


def _decision_setup(*, baseline: bool) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        del rng  # the spec's seeds make everything deterministic
        w = world()
        info = dict(check_decision_steps(w))
        return Prepared((lambda: plain_sequence(w)) if baseline else (lambda: framework_sequence(w)), info)

    return setup


def _decision_benchmarks() -> list[Benchmark]:
    width, height = SIZES[0]
    tag = f"{width}x{height}"
    params = {"width": width, "height": height, "rows": 10, "cols": 16, "spec": SPEC_FILE.relative_to(ROOT).as_posix(),
              "steps": DECISION_STEPS}
    return [
        Benchmark(
            name=f"pybullet_pipeline_act_{tag}", group="pybullet_decision_step", setup=_decision_setup(baseline=False),
            params={**params, "policy": "oracle"}, baseline=f"plain_pybullet_step_{tag}", batch=DECISION_STEPS,
            throughput_items=1.0, throughput_unit="steps/s",
            description="Pipeline.act(state, action, goal) per decision step on PyBullet: grasp target, projection "
                        "release, pick and drop, go home, settle, health, observe (RGB + mask + ground truth), "
                        "threshold perception, grid_path state, reward",
        ),
        Benchmark(
            name=f"plain_pybullet_step_{tag}", group="pybullet_decision_step", setup=_decision_setup(baseline=True),
            params=params, batch=DECISION_STEPS, throughput_items=1.0, throughput_unit="steps/s",
            description="baseline: the same constraint pivots, rod torques, step counts, settle and render with the "
                        "pybullet API, then Otsu + open/close + largest component + skeletonize + reshape-mean grid "
                        "(no key-point ordering, no checks)",
        ),
    ]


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
    if (width, height) == (w.scene.config.camera.width, w.scene.config.camera.height):
        scene, snapshot = w.scene, w.steps[0].before
    else:
        params = w.pipeline.resolved.configs["simulator"].model_dump()
        params["scene"]["camera"].update(width=width, height=height)
        made = PybulletSimulator(params).create_scene(seed=spawn_seed(w.pipeline.seed, "scene"))
        assert isinstance(made, PybulletRopeScene)
        scene = made
        scene.reset(seed=w.scenario.seed, scenario=w.scenario)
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
            info = dict(bench_mujoco.check_decision_steps(mw))
            return Prepared(lambda: bench_mujoco.framework_sequence(mw), {"actions": info["actions"]})
        w = world()
        info = dict(check_decision_steps(w))
        return Prepared(lambda: framework_sequence(w), {"actions": info["actions"]})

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
        assert truth is not None and truth.rope_mask is not None
        return Prepared(side.scene.observe, {"rope_px": int(truth.rope_mask.sum())})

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
    return [*_decision_benchmarks(), *_side_benchmarks()]
