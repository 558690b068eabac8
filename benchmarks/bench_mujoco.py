"""The MuJoCo decision step, its physics and its frames, each next to a plain MuJoCo script.

Groups (one report table each):

* ``mujoco_decision_step``: ``Pipeline.act`` of ``examples/dlo_reshape_mujoco.yaml`` (grasp target,
  release, pick and drop, go home, settle, observe, perceive, represent, reward) vs. a plain script
  with the ``mujoco`` API that does the same physics and the same two renders, then Otsu + skeleton
  + the 10x16 grid;
* ``mujoco_physics``: simulated physics steps per second with the rope at rest (``scene.settle``)
  and while the gripper drags a held vertex (``robot.move_to``), vs. the plain stepping loops;
* ``mujoco_render``: ms per RGB frame, per segmentation frame and per observation (both, plus
  ground truth) at 960x600 and 320x200, vs. ``mujoco.Renderer`` called directly.

The scene, its seed, the scenario and the oracle's actions are those of the example spec. The
framework's states are recorded once in setup (an oracle episode from the first evaluation
scenario); every timed call restores the recorded MuJoCo state (``mj_setState``, the integration
state) before it acts, so framework and plain script start every decision step from the same state.
Manipipe builds the plain script's model (``build_model``, the same MJCF) and gives it the recorded
states and decisions (grasp and release points and angles); from there on it uses only ``mujoco``,
numpy, OpenCV and scikit-image. Each baseline's setup checks that it computes what the framework
computes: bit-identical rope states after each decision step, the same frames and masks, the
same grid. What the plain script shares with PyBullet's (its loop, perception, the recorded world
and the check) is in ``benchmarks/plain_rope_script.py``.
"""

from __future__ import annotations

import atexit
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from benchmarks.common import Benchmark, Prepared, benchmark_with_baseline
from benchmarks.plain_rope_script import (
    ROOT,
    SETTLE_TIME,
    SIZES,
    Constants,
    PlainRopeScript,
    World,
    decision_step_benchmarks,
    quat_yaw,
    record_world,
    straight_line,
    yaw_quat,
)
from manipipe.core.types import FloatArray, Pose
from manipipe.plugins.simulators.mujoco.model import CAMERA, GRIPPER_GROUP, CableModel, build_model
from manipipe.plugins.simulators.mujoco.rendering import OffscreenRenderer, import_mujoco, select_backend
from manipipe.plugins.simulators.mujoco.simulator import MujocoScene, MujocoSimulator

PACKAGES = ("mujoco", "opencv-python-headless", "scikit-image", "PyOpenGL")
"""Distributions whose versions the runner records for this module."""

mujoco = import_mujoco()

SPEC_FILE = ROOT / "examples" / "dlo_reshape_mujoco.yaml"
REST_STEPS = 50
"""Physics steps a settle takes on a rope already at rest: settle.hold / timestep (0.1 s / 2 ms); checked."""
LIFT_STEPS = 92
"""Physics steps of the lift after a grasp: (approach - clearance) / speed / timestep (46 mm, 0.25 m/s); checked."""
STATE_SPEC = int(mujoco.mjtState.mjSTATE_INTEGRATION)
"""What ``mj_getState`` records and ``mj_setState`` restores: everything integration depends on."""


# ------------------------------------------------------------------------------------ the plain script


class PlainScript(PlainRopeScript[FloatArray]):
    """The rope pick-and-drop loop written against the ``mujoco`` API only.

    The loop is :class:`~benchmarks.plain_rope_script.PlainRopeScript`'s; here the gripper is a
    mocap body moved one timestep at a time, a grasp is the connect equality, a jump to a move's end
    advances the clock by the rest of the move, and going home holding nothing is a jump with no
    stepping.
    """

    def __init__(self, model: Any, ids: CableModel, constants: Constants, *, width: int, height: int) -> None:
        super().__init__(constants)
        self.m = model
        self.d = mujoco.MjData(model)
        self.vertex_qpos = ids.vertex_qpos
        self.vertex_dofs = ids.vertex_dofs
        self.vertex_origin = ids.vertex_origin
        self.vertex_bodies = ids.vertex_bodies
        self.mocap = ids.gripper_mocap
        self.eq = ids.grasp_eq
        self.flex = ids.flex_id
        self.home = np.array(ids.home, dtype=np.float64)
        self.home_quat = yaw_quat(0.0)
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self.option = mujoco.MjvOption()
        self.option.geomgroup[GRIPPER_GROUP] = 0
        self.option.flags[mujoco.mjtVisFlag.mjVIS_FLEXVERT] = True
        self.segid = np.uint32(0)
        atexit.register(self.renderer.close)

    # -------------------------------------------------------------- state
    def restore(self, state: FloatArray) -> None:
        mujoco.mj_setState(self.m, self.d, state, STATE_SPEC)

    def step(self) -> None:
        mujoco.mj_step(self.m, self.d)
        self.physics_steps += 1

    def vertices(self) -> FloatArray:
        return np.asarray(self.vertex_origin + self.d.qpos[self.vertex_qpos])

    def fastest(self) -> float:
        return float(np.linalg.norm(self.d.qvel[self.vertex_dofs], axis=1).max())

    # -------------------------------------------------------------- gripper
    def holding(self) -> bool:
        return bool(self.d.eq_active[self.eq])

    def path(self, goal: FloatArray, goal_yaw: float) -> tuple[FloatArray, FloatArray]:
        """Mocap positions and quaternions, one per timestep, of a straight move to ``goal``."""
        d = self.d
        positions, yaws = straight_line(d.mocap_pos[self.mocap].copy(), quat_yaw(d.mocap_quat[self.mocap]), goal,
                                        goal_yaw, self.c)
        quats = np.zeros((len(yaws), 4))
        quats[:, 0] = np.cos(0.5 * yaws)
        quats[:, 3] = np.sin(0.5 * yaws)
        return positions, quats

    def waypoints(self, goal: FloatArray, goal_yaw: float) -> NDArray[np.float64]:
        """Rows ``(x, y, z, qw, qx, qy, qz)`` of the mocap body (see :meth:`path`)."""
        return np.hstack(self.path(goal, goal_yaw))

    def set_gripper(self, waypoint: NDArray[np.float64]) -> None:
        self.d.mocap_pos[self.mocap] = waypoint[:3]
        self.d.mocap_quat[self.mocap] = waypoint[3:]

    def skip_to(self, waypoint: NDArray[np.float64], skipped_steps: int) -> None:
        self.set_gripper(waypoint)
        self.d.time += skipped_steps * self.c.timestep

    def grasp(self) -> int | None:
        """Attach the rope vertex nearest the fingers with the connect equality, if within reach."""
        m, d = self.m, self.d
        distances = np.linalg.norm(self.vertices() - d.mocap_pos[self.mocap], axis=1)
        index = int(np.argmin(distances))
        if distances[index] > self.c.reach:
            return None
        d.eq_active[self.eq] = 0
        m.eq_obj2id[self.eq] = self.vertex_bodies[index]
        m.eq_data[self.eq, :6] = 0.0
        d.eq_active[self.eq] = 1
        return index

    def release(self) -> None:
        self.d.eq_active[self.eq] = 0

    def go_home(self) -> None:
        self.d.mocap_pos[self.mocap] = self.home
        self.d.mocap_quat[self.mocap] = self.home_quat

    # -------------------------------------------------------------- camera and perception
    def find_segid(self) -> None:
        """The segmentation colour of the rope's flex (its scene geom id + 1), looked up once."""
        mujoco.mj_forward(self.m, self.d)
        self.renderer.update_scene(self.d, camera=CAMERA, scene_option=self.option)
        scene = self.renderer.scene
        ids = [g.segid + 1 for g in scene.geoms[: scene.ngeom]
               if g.objtype == int(mujoco.mjtObj.mjOBJ_FLEX) and g.objid == self.flex]
        if len(ids) != 1:
            raise RuntimeError(f"expected one scene geom for the rope's flex, found {len(ids)}")
        self.segid = np.uint32(ids[0])

    def rgb(self) -> NDArray[np.uint8]:
        """One RGB frame (scene update + render)."""
        self.renderer.update_scene(self.d, camera=CAMERA, scene_option=self.option)
        return self.renderer.render()

    def _segmentation(self) -> NDArray[np.bool_]:
        flags = self.renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        ids = self.renderer.render()
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = False
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = False
        packed = (ids[..., 0].astype(np.uint32) | (ids[..., 1].astype(np.uint32) << 8)
                  | (ids[..., 2].astype(np.uint32) << 16))
        return np.asarray(packed == self.segid)

    def segmentation(self) -> NDArray[np.bool_]:
        """One segmentation frame (scene update + ID-colour render) reduced to the rope's mask."""
        self.renderer.update_scene(self.d, camera=CAMERA, scene_option=self.option)
        return self._segmentation()

    def observe(self) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
        """Forward, one scene update, the RGB and the segmentation render."""
        mujoco.mj_forward(self.m, self.d)
        rgb = self.rgb()
        return rgb, self._segmentation()


# -------------------------------------------------------------------------------------------- the world


class MujocoWorld(World[MujocoScene, FloatArray, PlainScript]):
    """The example spec's pipeline, its recorded steps (MuJoCo integration states) and the plain script."""

    vertex_tolerance_m: ClassVar[float] = 1e-6

    def restore_framework(self, state: FloatArray) -> None:
        mujoco.mj_setState(self.scene.model, self.scene.data, state, STATE_SPEC)
        self.scene.robot.open_gripper()

    def engine_differences(self) -> tuple[list[str], dict[str, float]]:
        """The simulated clocks must agree; the joint velocities' difference is reported."""
        plain, framework = self.plain.d, self.scene.data
        problems = [] if plain.time == framework.time else [f"simulated time {plain.time} vs {framework.time}"]
        return problems, {"max_qvel_diff": float(np.abs(plain.qvel - framework.qvel).max())}

    def stepped_facts(self, physics_steps: list[int]) -> dict[str, Any]:
        return {"stepped_time_s": [round(n * self.constants.timestep, 3) for n in physics_steps]}


def get_state(model: Any, data: Any) -> FloatArray:
    state = np.empty(mujoco.mj_stateSize(model, STATE_SPEC))
    mujoco.mj_getState(model, data, state, STATE_SPEC)
    return state


def _plain_script(scene: MujocoScene, constants: Constants, *, width: int, height: int) -> PlainScript:
    """A plain script on its own compiled copy of the scene's model (the same MJCF, the same seed)."""
    select_backend(scene.settings.render_backend)
    cable_model = build_model(scene.settings, scene.config)
    plain = PlainScript(cable_model.model, cable_model, constants, width=width, height=height)
    plain.restore(get_state(scene.model, scene.data))
    plain.find_segid()
    return plain


def _camera_plain_script(scene: MujocoScene, constants: Constants) -> PlainScript:
    """A plain script rendering at the scene camera's size."""
    return _plain_script(scene, constants, width=scene.config.camera.width, height=scene.config.camera.height)


@functools.cache
def world() -> MujocoWorld:
    """Build the example spec's pipeline, record its oracle steps, build the plain script (once per process)."""
    return record_world(MujocoWorld, SPEC_FILE, MujocoScene, policy_stream="bench_mujoco",
                        save_state=lambda scene, _: get_state(scene.model, scene.data),
                        constants=Constants.of_framework, plain=_camera_plain_script)


# ------------------------------------------------------------------------------------------- physics


def _rest_setup(*, baseline: bool) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        del rng
        w = world()
        w.check_decision_steps()
        at_rest = w.steps[0].before
        scene, plain = w.scene, w.plain
        # check: from the settled state both settle for exactly the hold time
        w.restore_framework(at_rest)
        framework_s = scene.settle(max_time=SETTLE_TIME)
        plain.restore(at_rest)
        plain.physics_steps = 0
        plain.settle()
        hold = w.constants.settle_hold
        if hold != REST_STEPS:
            raise RuntimeError(f"the settle hold is {hold} steps, the benchmark's batch assumes {REST_STEPS}")
        if plain.physics_steps != hold or not math.isclose(framework_s, hold * w.constants.timestep):
            raise RuntimeError(f"at rest, the plain settle took {plain.physics_steps} steps and the framework "
                               f"{framework_s} s; expected {hold} steps")
        if not np.array_equal(plain.vertices(), scene.vertices()):
            raise RuntimeError("at rest, the plain settle and scene.settle end in different rope states")
        info = {"physics_steps": hold, "timestep_s": w.constants.timestep}
        if baseline:
            def plain_settle() -> None:
                plain.restore(at_rest)
                plain.settle()

            return Prepared(plain_settle, info)

        def framework_settle() -> None:
            mujoco.mj_setState(scene.model, scene.data, at_rest, STATE_SPEC)
            scene.settle(max_time=SETTLE_TIME)

        return Prepared(framework_settle, info)

    return setup


@functools.cache
def holding_state() -> dict[str, Any]:
    """The state just after the first recorded grasp attached its vertex, and the lift that follows it (once)."""
    w = world()
    plain, c, step = w.plain, w.constants, w.steps[0]
    plain.restore(step.before)
    decision = step.decision
    plain.release()
    plain.move(decision.grasp + np.array([0.0, 0.0, c.approach]), decision.grasp_yaw)
    plain.move(decision.grasp + np.array([0.0, 0.0, c.clearance]), decision.grasp_yaw)
    held = plain.grasp()
    if held is None:
        raise RuntimeError("the first recorded grasp catches nothing in the plain script")
    goal = decision.grasp + np.array([0.0, 0.0, c.approach])
    positions, quats = plain.path(goal, decision.grasp_yaw)
    return {"state": get_state(plain.m, plain.d), "vertex": held, "body": int(plain.vertex_bodies[held]),
            "positions": positions, "quats": quats, "goal": goal, "yaw": decision.grasp_yaw}


def _drag_setup(*, baseline: bool) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        del rng
        w = world()
        w.check_decision_steps()
        held = holding_state()
        scene, plain, robot = w.scene, w.plain, w.scene.robot
        state, body, positions, quats = held["state"], held["body"], held["positions"], held["quats"]
        eq = plain.eq
        target = Pose.from_xyz_yaw(*(float(v) for v in held["goal"]), yaw=held["yaw"])

        def framework_drag() -> None:
            mujoco.mj_setState(scene.model, scene.data, state, STATE_SPEC)
            scene.model.eq_obj2id[eq] = body
            scene.model.eq_data[eq, :6] = 0.0
            robot.attached = held["vertex"]
            robot.move_to(target)

        def plain_drag() -> None:
            m, d, mocap = plain.m, plain.d, plain.mocap
            plain.restore(state)
            m.eq_obj2id[eq] = body
            for k in range(1, len(positions)):
                d.mocap_pos[mocap] = positions[k]
                d.mocap_quat[mocap] = quats[k]
                mujoco.mj_step(m, d)

        framework_drag()
        plain_drag()
        if not np.array_equal(plain.vertices(), scene.vertices()):
            raise RuntimeError("holding a vertex, the plain drag and robot.move_to end in different rope states")
        steps = len(positions) - 1
        if steps != LIFT_STEPS:
            raise RuntimeError(f"the lift takes {steps} physics steps, the benchmark's batch assumes {LIFT_STEPS}")
        info = {"physics_steps": steps, "timestep_s": w.constants.timestep, "held_vertex": held["vertex"]}
        return Prepared(plain_drag if baseline else framework_drag, info)

    return setup


_PHYSICS = (
    ("mujoco_settle_at_rest", "plain_settle_at_rest", _rest_setup, {"rope": "settled", "gripper": "home"}, REST_STEPS,
     "scene.settle(max_time=2) on the settled rope, per physics step: mj_step, vertex speeds, fault checks every 10 "
     "steps; stops after the 0.1 s hold",
     "baseline: mj_step + max vertex speed per step until the same hold"),
    ("mujoco_move_holding", "plain_drag_holding", _drag_setup, {"rope": "one vertex held", "move": "lift 46 mm"},
     LIFT_STEPS,
     "robot.move_to(pose) holding a rope vertex, per physics step: IK, trajectory, mocap pose per step, mj_step, "
     "fault checks every 10 steps",
     "baseline: the same precomputed mocap waypoints, set + mj_step per step"),
)
"""Per physics benchmark: name, baseline name, setup factory, params, physics steps per call, descriptions."""


def _physics_benchmarks() -> list[Benchmark]:
    out: list[Benchmark] = []
    for name, baseline_name, setup, params, steps, text, plain_text in _PHYSICS:
        out += benchmark_with_baseline(
            name=name, baseline_name=baseline_name, group="mujoco_physics", setup=setup(baseline=False),
            baseline_setup=setup(baseline=True), description=text, baseline_description=plain_text,
            params={**params, "steps": steps}, batch=steps, throughput_items=1.0, throughput_unit="physics steps/s",
        )
    return out


# ------------------------------------------------------------------------------------------- rendering


@dataclass
class Camera:
    """A framework scene, a framework renderer and a plain script at one image size, and a settled state."""

    scene: MujocoScene
    renderer: OffscreenRenderer
    plain: PlainScript
    at_rest: FloatArray


@functools.cache
def camera_world(width: int, height: int) -> Camera:
    """The spec's scene at ``width x height``, reset to the benchmark scenario, and its plain script."""
    w = world()
    if w.has_camera_size(width, height):
        scene, plain, at_rest = w.scene, w.plain, w.steps[0].before
    else:
        scene = w.scene_with_camera(MujocoSimulator, width, height)
        at_rest = get_state(scene.model, scene.data)
        plain = _plain_script(scene, w.constants, width=width, height=height)
    # the framework's renderer class, configured as the scene configures its own
    renderer = OffscreenRenderer(scene.model, width=width, height=height, camera=CAMERA,
                                 backend=scene.settings.render_backend, shadows=scene.config.lighting.shadows,
                                 hidden_groups=(GRIPPER_GROUP,))
    return Camera(scene=scene, renderer=renderer, plain=plain, at_rest=at_rest)


def _render_setup(width: int, height: int, what: str, *, baseline: bool) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        del rng
        cam = camera_world(width, height)
        scene, plain, renderer = cam.scene, cam.plain, cam.renderer
        mujoco.mj_setState(scene.model, scene.data, cam.at_rest, STATE_SPEC)
        scene.robot.open_gripper()
        plain.restore(cam.at_rest)
        flex, objtype = scene.cable_model.flex_id, int(mujoco.mjtObj.mjOBJ_FLEX)
        mujoco.mj_forward(scene.model, scene.data)
        mujoco.mj_forward(plain.m, plain.d)
        observation = scene.observe()
        rgb, mask = plain.observe()
        truth = observation.ground_truth
        assert truth is not None and truth.cable_mask is not None
        if not (np.array_equal(rgb, observation.image().rgb) and np.array_equal(mask, truth.cable_mask)
                and np.array_equal(plain.rgb(), renderer.rgb(scene.data))
                and np.array_equal(plain.segmentation(), renderer.mask(scene.data, objtype=objtype, objid=flex))):
            raise RuntimeError(f"{width}x{height}: the plain renders differ from the framework's")
        info = {"rope_px": int(mask.sum()), "backend": renderer.backend}
        funcs: dict[str, Callable[[], object]] = {
            "rgb": lambda: renderer.rgb(scene.data),
            "segmentation": lambda: renderer.mask(scene.data, objtype=objtype, objid=flex),
            "observe": scene.observe,
        }
        plain_funcs: dict[str, Callable[[], object]] = {
            "rgb": plain.rgb, "segmentation": plain.segmentation, "observe": plain.observe,
        }
        return Prepared((plain_funcs if baseline else funcs)[what], info)

    return setup


_RENDER_TEXT = {
    "rgb": ("OffscreenRenderer.rgb(data): scene update + render + contiguous copy",
            "baseline: mujoco.Renderer update_scene + render"),
    "segmentation": ("OffscreenRenderer.mask(data, flex): scene update, segid lookup over the scene's geoms, "
                     "ID-colour render, packed ids == segid",
                     "baseline: update_scene + ID-colour render + packed ids == the rope's segid (looked up once)"),
    "observe": ("scene.observe(): mj_forward, RGB frame, mask frame (its own scene update), ground truth "
                "(vertices, speeds, gripper)",
                "baseline: mj_forward, one update_scene, RGB render, ID-colour render, packed ids == segid"),
}


def _render_benchmarks() -> list[Benchmark]:
    out = []
    for width, height in SIZES:
        tag = f"{width}x{height}"
        for what, (text, plain_text) in _RENDER_TEXT.items():
            out += benchmark_with_baseline(
                name=f"mujoco_{what}_{tag}", baseline_name=f"plain_{what}_{tag}", group="mujoco_render",
                setup=_render_setup(width, height, what, baseline=False),
                baseline_setup=_render_setup(width, height, what, baseline=True), description=text,
                baseline_description=plain_text, params={"width": width, "height": height, "shadows": False},
                throughput_items=1.0, throughput_unit="frames/s",
            )
    return out


def benchmarks() -> list[Benchmark]:
    """Every benchmark of this module, grouped, each baseline right after what it is compared with."""
    decision = decision_step_benchmarks("mujoco", SPEC_FILE, world,
                                        plain_work="the same mocap waypoints, step counts, settle and two renders")
    return [*decision, *_physics_benchmarks(), *_render_benchmarks()]
