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
same grid.
"""

from __future__ import annotations

import atexit
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from skimage.morphology import skeletonize

from benchmarks.common import Benchmark, Prepared
from manipipe.core.pipeline import SETTLE_TIME, Pipeline
from manipipe.core.protocols import evaluation_scenarios
from manipipe.core.seeding import spawn_rng, spawn_seed
from manipipe.core.spec import load_spec
from manipipe.core.types import Pose, RopeState, Scenario
from manipipe.plugins.simulators.mujoco.model import CAMERA, GRIPPER_GROUP, RopeModel, build_model
from manipipe.plugins.simulators.mujoco.rendering import OffscreenRenderer, import_mujoco, select_backend
from manipipe.plugins.simulators.mujoco.simulator import MujocoRopeScene, MujocoSimulator

PACKAGES = ("mujoco", "opencv-python-headless", "scikit-image", "PyOpenGL")
"""Distributions whose versions the runner records for this module."""

mujoco = import_mujoco()

ROOT = Path(__file__).resolve().parents[1]
SPEC_FILE = ROOT / "examples" / "dlo_reshape_mujoco.yaml"
SIZES: tuple[tuple[int, int], ...] = ((960, 600), (320, 200))
"""Image sizes ``(width, height)``: the spec's camera and a small one; both divide into the 10x16 grid."""

SCENARIO_INDEX = 0
"""Which evaluation scenario of the spec the decision steps come from."""
DECISION_STEPS = 3
"""Oracle decision steps recorded from the scenario's reset; one timed call runs all of them (``batch``)."""
REST_STEPS = 50
"""Physics steps a settle takes on a rope already at rest: settle.hold / timestep (0.1 s / 2 ms); checked."""
LIFT_STEPS = 92
"""Physics steps of the lift after a grasp: (approach - clearance) / speed / timestep (46 mm, 0.25 m/s); checked."""
STATE_SPEC = int(mujoco.mjtState.mjSTATE_INTEGRATION)
"""What ``mj_getState`` records and ``mj_setState`` restores: everything integration depends on."""

FloatArray = NDArray[np.float64]


# ------------------------------------------------------------------------------------ the plain script


def _yaw_quat(yaw: float) -> FloatArray:
    """The quaternion of a rotation by ``yaw`` about world z (the expressions manipipe's Pose uses)."""
    half = 0.5 * yaw
    return np.array([np.cos(half), 0.0, 0.0, np.sin(half)])


def _quat_yaw(quat: FloatArray) -> float:
    """The yaw of a quaternion ``(w, x, y, z)``."""
    w, x, y, z = (float(c) for c in quat)
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def _wrap(angle: float) -> float:
    return float((angle + math.pi) % (2.0 * math.pi) - math.pi)


@dataclass(frozen=True)
class Decision:
    """What the plain script is told to do in one decision step (the framework's grasp and release)."""

    grasp: FloatArray
    """``(3,)`` world grasp point."""
    grasp_yaw: float
    release: FloatArray | None
    """``(3,)`` world release point (None: no drop)."""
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
    skeleton: NDArray[np.bool_]
    grid: NDArray[np.uint8]


def _ellipse(size: int) -> NDArray[np.uint8]:
    return np.asarray(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)), dtype=np.uint8)


class PlainScript:
    """The rope pick-and-drop loop written against the ``mujoco`` API only.

    It mirrors the framework's physics step for step, shortcuts included: the gripper is a mocap
    body moved one timestep at a time at ``gripper.speed`` (and ``yaw_speed``); while it holds
    nothing, a move stops being stepped once every rope vertex has been slower than the settle
    velocity for the hold time (the mocap body jumps to the move's end and the clock advances by
    the rest of the move); going home holding nothing is a jump with no stepping; the settle stops
    after the same hold, or after ``SETTLE_TIME``. What it leaves out: health checks, result
    objects, validation, the ordered key-point path.
    """

    def __init__(self, model: Any, ids: RopeModel, constants: Constants, *, width: int, height: int) -> None:
        self.m = model
        self.d = mujoco.MjData(model)
        self.c = constants
        self.vertex_qpos = ids.vertex_qpos
        self.vertex_dofs = ids.vertex_dofs
        self.vertex_origin = ids.vertex_origin
        self.vertex_bodies = ids.vertex_bodies
        self.mocap = ids.gripper_mocap
        self.eq = ids.grasp_eq
        self.flex = ids.flex_id
        self.home = np.array(ids.home, dtype=np.float64)
        self.home_quat = _yaw_quat(0.0)
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self.option = mujoco.MjvOption()
        self.option.geomgroup[GRIPPER_GROUP] = 0
        self.option.flags[mujoco.mjtVisFlag.mjVIS_FLEXVERT] = True
        self.open_k = _ellipse(constants.open_kernel)
        self.close_k = _ellipse(constants.close_kernel)
        self.segid = np.uint32(0)
        self.physics_steps = 0
        atexit.register(self.renderer.close)

    # -------------------------------------------------------------- state
    def restore(self, state: FloatArray) -> None:
        mujoco.mj_setState(self.m, self.d, state, STATE_SPEC)

    def vertices(self) -> FloatArray:
        return np.asarray(self.vertex_origin + self.d.qpos[self.vertex_qpos])

    def _fastest(self) -> float:
        return float(np.linalg.norm(self.d.qvel[self.vertex_dofs], axis=1).max())

    # -------------------------------------------------------------- gripper
    def path(self, goal: FloatArray, goal_yaw: float) -> tuple[FloatArray, FloatArray]:
        """Mocap positions and quaternions, one per timestep, of a straight move to ``goal``."""
        c, d = self.c, self.d
        start = d.mocap_pos[self.mocap].copy()
        start_yaw = _quat_yaw(d.mocap_quat[self.mocap])
        delta = goal - start
        turn = _wrap(_wrap(_quat_yaw(_yaw_quat(goal_yaw))) - start_yaw)  # the yaw a top-down pose holds
        duration = max(float(np.linalg.norm(delta)) / c.speed, abs(turn) / c.yaw_speed)
        steps = max(1, math.ceil(duration / c.timestep - 1e-9))
        s = np.arange(steps + 1) / steps
        positions = start + s[:, None] * delta
        yaws = (start_yaw + s * turn + math.pi) % (2.0 * math.pi) - math.pi
        quats = np.zeros((steps + 1, 4))
        quats[:, 0] = np.cos(0.5 * yaws)
        quats[:, 3] = np.sin(0.5 * yaws)
        return positions, quats

    def move(self, goal: FloatArray, goal_yaw: float, *, holding: bool) -> None:
        """Move the mocap gripper to ``goal``, stepping physics every timestep (see the class doc)."""
        positions, quats = self.path(goal, goal_yaw)
        m, d, mocap, dt = self.m, self.d, self.mocap, self.c.timestep
        steps = len(positions) - 1
        hold, velocity = self.c.settle_hold, self.c.settle_velocity
        still = 0
        for k in range(1, steps + 1):
            if not holding and still >= hold:
                d.mocap_pos[mocap] = positions[-1]
                d.mocap_quat[mocap] = quats[-1]
                d.time += (steps - k + 1) * dt
                break
            d.mocap_pos[mocap] = positions[k]
            d.mocap_quat[mocap] = quats[k]
            mujoco.mj_step(m, d)
            self.physics_steps += 1
            if not holding:
                still = still + 1 if self._fastest() < velocity else 0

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

    def settle(self) -> None:
        c = self.c
        still = 0
        for _ in range(math.ceil(c.settle_time / c.timestep - 1e-9)):
            mujoco.mj_step(self.m, self.d)
            self.physics_steps += 1
            fastest = self._fastest()
            if not math.isfinite(fastest):
                return
            still = still + 1 if fastest < c.settle_velocity else 0
            if still >= c.settle_hold:
                return

    def pick_and_drop(self, decision: Decision) -> int | None:
        """Approach at z* + approach, descend, attach, lift; carry, lower, release, retreat; home; settle."""
        c, d = self.c, self.d
        above = np.array([0.0, 0.0, c.approach])
        low = np.array([0.0, 0.0, c.clearance])
        d.eq_active[self.eq] = 0
        self.move(decision.grasp + above, decision.grasp_yaw, holding=False)
        self.move(decision.grasp + low, decision.grasp_yaw, holding=False)
        held = self.grasp()
        self.move(decision.grasp + above, decision.grasp_yaw, holding=held is not None)
        if held is not None and decision.release is not None:
            self.move(decision.release + above, decision.release_yaw, holding=True)
            self.move(decision.release + low, decision.release_yaw, holding=True)
            d.eq_active[self.eq] = 0
            self.move(decision.release + above, decision.release_yaw, holding=False)
        d.eq_active[self.eq] = 0
        d.mocap_pos[self.mocap] = self.home
        d.mocap_quat[self.mocap] = self.home_quat
        self.settle()
        return held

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

    def perceive(self, rgb: NDArray[np.uint8]) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.uint8]]:
        """Grey, blur, inverse Otsu, open, close, largest component, skeleton, grid (no ordering, no checks)."""
        c = self.c
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        gray = cv2.GaussianBlur(gray, (c.blur, c.blur), 0)
        _, fg = cv2.threshold(gray, 0, 1, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU)
        fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, self.open_k)
        fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, self.close_k)
        n_labels, labels, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
        rope = labels == 1 + int(np.argmax(stats[1:n_labels, cv2.CC_STAT_AREA]))
        skeleton = np.asarray(skeletonize(rope), dtype=np.bool_)  # type: ignore[no-untyped-call]
        h, w = rope.shape
        grid = (rope.reshape(c.rows, h // c.rows, c.cols, w // c.cols).mean(axis=(1, 3))
                >= c.grid_threshold).astype(np.uint8)
        return rope, skeleton, grid

    def decision_step(self, decision: Decision) -> PlainFrame:
        """Pick and drop, settle, observe, perceive."""
        self.pick_and_drop(decision)
        rgb, mask = self.observe()
        rope, skeleton, grid = self.perceive(rgb)
        return PlainFrame(rgb=rgb, mask=mask, rope=rope, skeleton=skeleton, grid=grid)


# -------------------------------------------------------------------------------------------- the world


@dataclass
class Step:
    """One recorded framework decision step."""

    state: RopeState
    action: int
    before: FloatArray
    """The MuJoCo integration state it starts from."""
    decision: Decision
    vertices: FloatArray
    """Rope vertices after the step (the continuous run)."""
    grid: NDArray[np.uint8]
    sim_time: float


@dataclass
class World:
    """The framework pipeline of the example spec, its recorded oracle steps and the plain script."""

    pipeline: Pipeline
    scene: MujocoRopeScene
    scenario: Scenario
    steps: list[Step]
    constants: Constants
    plain: PlainScript
    check: dict[str, Any] = field(default_factory=dict)
    holding: dict[str, Any] = field(default_factory=dict)


def get_state(model: Any, data: Any) -> FloatArray:
    state = np.empty(mujoco.mj_stateSize(model, STATE_SPEC))
    mujoco.mj_getState(model, data, state, STATE_SPEC)
    return state


def _constants(scene: MujocoRopeScene, pipeline: Pipeline) -> Constants:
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
        rows=representation.rows, cols=representation.cols, grid_threshold=representation.grid_threshold,
        blur=perception.blur_kernel, open_kernel=perception.open_kernel, close_kernel=perception.close_kernel,
    )


def _decision(pipeline: Pipeline, state: RopeState, action: int) -> Decision:
    """The framework's grasp and release for ``action`` (what its act() computes first), for the plain script."""
    grasp = pipeline.representation.grasp_target(state, action)
    release = pipeline.release_rule.release(state=state, grasp=grasp)
    if grasp.world is None:
        raise RuntimeError(f"action {action} has no grasp point")
    return Decision(grasp=np.array(grasp.world, dtype=np.float64), grasp_yaw=float(grasp.angle),
                    release=None if release.world is None else np.array(release.world, dtype=np.float64),
                    release_yaw=float(grasp.angle + release.rotation))


def _plain_script(scene: MujocoRopeScene, constants: Constants, *, width: int, height: int) -> PlainScript:
    """A plain script on its own compiled copy of the scene's model (the same MJCF, the same seed)."""
    select_backend(scene.settings.render_backend)
    rope_model = build_model(scene.settings, scene.config, seed=scene.seed)
    plain = PlainScript(rope_model.model, rope_model, constants, width=width, height=height)
    plain.restore(get_state(scene.model, scene.data))
    plain.find_segid()
    return plain


@functools.cache
def world() -> World:
    """Build the example spec's pipeline, record its oracle steps, build the plain script (once per process)."""
    resolved = load_spec(SPEC_FILE)
    pipeline = Pipeline(resolved)
    scenario = evaluation_scenarios(pipeline, resolved.spec.evaluate)[SCENARIO_INDEX]
    _, _, state = pipeline.reset(scenario)
    scene = pipeline.scene
    if not isinstance(scene, MujocoRopeScene) or not isinstance(state, RopeState):
        raise RuntimeError("the example spec should build a MuJoCo rope scene and RopeStates")
    rng = spawn_rng(resolved.spec.seed, "bench_mujoco", "policy")
    steps: list[Step] = []
    for index in range(DECISION_STEPS):
        action = pipeline.policy.act(state, rng=rng, explore=False)
        before = get_state(scene.model, scene.data)
        decision = _decision(pipeline, state, action)
        _, _, next_state, record = pipeline.act(state, action, scenario.goal, step=index)
        if record.fault is not None or record.void_grasp or record.perception_failed:
            raise RuntimeError(f"recorded step {index} is not a clean pick and drop: {record.to_json()}")
        assert isinstance(next_state, RopeState)
        steps.append(Step(state=state, action=action, before=before, decision=decision,
                          vertices=scene.vertices(), grid=next_state.current_grid.copy(), sim_time=record.sim_time))
        state = next_state
    constants = _constants(scene, pipeline)
    width, height = scene.config.camera.width, scene.config.camera.height
    return World(pipeline=pipeline, scene=scene, scenario=scenario, steps=steps, constants=constants,
                 plain=_plain_script(scene, constants, width=width, height=height))


def restore_framework(w: World, step: Step) -> None:
    """Put the framework's scene back in the state ``step`` starts from (gripper open, at home)."""
    mujoco.mj_setState(w.scene.model, w.scene.data, step.before, STATE_SPEC)
    w.scene.robot.open_gripper()


def framework_sequence(w: World) -> None:
    """The recorded decision steps through ``Pipeline.act``, each from its recorded state."""
    pipeline, goal = w.pipeline, w.scenario.goal
    for index, step in enumerate(w.steps):
        restore_framework(w, step)
        pipeline.act(step.state, step.action, goal, step=index)


def plain_sequence(w: World) -> None:
    """The same decision steps through the plain script, each from the same recorded state."""
    plain = w.plain
    for step in w.steps:
        plain.restore(step.before)
        plain.decision_step(step.decision)


def check_decision_steps(w: World) -> dict[str, Any]:
    """Run every recorded step on both sides from its recorded state and compare (once per process).

    Raises:
        RuntimeError: when the framework does not repeat its own continuous run, or the plain
            script's rope state, frames, masks or grid differ from the framework's.
    """
    if w.check:
        return w.check
    pipeline, scene, plain = w.pipeline, w.scene, w.plain
    worst_repeat = worst_plain = worst_qvel = 0.0
    physics_steps = []
    for index, step in enumerate(w.steps):
        restore_framework(w, step)
        observation, _, next_state, _ = pipeline.act(step.state, step.action, w.scenario.goal, step=index)
        assert isinstance(next_state, RopeState)
        framework_vertices = scene.vertices()
        worst_repeat = max(worst_repeat, float(np.abs(framework_vertices - step.vertices).max()))
        plain.restore(step.before)
        plain.physics_steps = 0
        frame = plain.decision_step(step.decision)
        physics_steps.append(plain.physics_steps)
        worst_plain = max(worst_plain, float(np.abs(plain.vertices() - framework_vertices).max()))
        worst_qvel = max(worst_qvel, float(np.abs(plain.d.qvel - scene.data.qvel).max()))
        truth = observation.ground_truth
        assert truth is not None and truth.rope_mask is not None and next_state.current_mask is not None
        problems = []
        if plain.d.time != scene.data.time:
            problems.append(f"simulated time {plain.d.time} vs {scene.data.time}")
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
    if worst_repeat > 0.0 or worst_plain > 1e-6:
        raise RuntimeError(f"rope vertices differ: restored framework vs its continuous run {worst_repeat:.3g} m, "
                           f"plain vs framework {worst_plain:.3g} m (tolerance 1e-6 m)")
    w.check = {
        "decision_steps": len(w.steps),
        "actions": [s.action for s in w.steps],
        "physics_steps": physics_steps,
        "stepped_time_s": [round(n * w.constants.timestep, 3) for n in physics_steps],
        "sim_time_s": [round(s.sim_time, 3) for s in w.steps],
        "max_vertex_diff_m": worst_plain,
        "max_qvel_diff": worst_qvel,
        "frames_masks_grids_equal": True,
    }
    return w.check


def _decision_setup(*, baseline: bool) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        del rng  # the spec's seeds make everything deterministic
        w = world()
        info = dict(check_decision_steps(w))
        if baseline:
            return Prepared(lambda: plain_sequence(w), info)
        return Prepared(lambda: framework_sequence(w), info)

    return setup


def _decision_benchmarks() -> list[Benchmark]:
    width, height = SIZES[0]
    tag = f"{width}x{height}"
    params = {"width": width, "height": height, "rows": 10, "cols": 16, "spec": SPEC_FILE.relative_to(ROOT).as_posix(),
              "steps": DECISION_STEPS}
    return [
        Benchmark(
            name=f"mujoco_pipeline_act_{tag}", group="mujoco_decision_step", setup=_decision_setup(baseline=False),
            params={**params, "policy": "oracle"}, baseline=f"plain_mujoco_step_{tag}", batch=DECISION_STEPS,
            throughput_items=1.0, throughput_unit="steps/s",
            description="Pipeline.act(state, action, goal) per decision step: grasp target, projection release, "
                        "pick and drop, go home, settle, health, observe (RGB + mask + ground truth), threshold "
                        "perception, grid_path state, reward",
        ),
        Benchmark(
            name=f"plain_mujoco_step_{tag}", group="mujoco_decision_step", setup=_decision_setup(baseline=True),
            params=params, batch=DECISION_STEPS, throughput_items=1.0, throughput_unit="steps/s",
            description="baseline: the same mocap waypoints, step counts, settle and two renders with the mujoco "
                        "API, then Otsu + open/close + largest component + skeletonize + reshape-mean grid "
                        "(no key-point ordering, no checks)",
        ),
    ]


# ------------------------------------------------------------------------------------------- physics


def _rest_setup(*, baseline: bool) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        del rng
        w = world()
        check_decision_steps(w)
        at_rest = w.steps[0].before
        scene, plain = w.scene, w.plain
        # check: from the settled state both settle for exactly the hold time
        restore_framework(w, w.steps[0])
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


def holding_state(w: World) -> dict[str, Any]:
    """The state just after the first recorded grasp attached its vertex, and the lift that follows it."""
    if w.holding:
        return w.holding
    plain, c, step = w.plain, w.constants, w.steps[0]
    plain.restore(step.before)
    decision = step.decision
    plain.d.eq_active[plain.eq] = 0
    plain.move(decision.grasp + np.array([0.0, 0.0, c.approach]), decision.grasp_yaw, holding=False)
    plain.move(decision.grasp + np.array([0.0, 0.0, c.clearance]), decision.grasp_yaw, holding=False)
    held = plain.grasp()
    if held is None:
        raise RuntimeError("the first recorded grasp catches nothing in the plain script")
    goal = decision.grasp + np.array([0.0, 0.0, c.approach])
    positions, quats = plain.path(goal, decision.grasp_yaw)
    w.holding = {"state": get_state(plain.m, plain.d), "vertex": held, "body": int(plain.vertex_bodies[held]),
                 "positions": positions, "quats": quats, "goal": goal, "yaw": decision.grasp_yaw}
    return w.holding


def _drag_setup(*, baseline: bool) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        del rng
        w = world()
        check_decision_steps(w)
        held = holding_state(w)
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


def _physics_benchmarks() -> list[Benchmark]:
    w_hold, lift_steps = REST_STEPS, LIFT_STEPS
    rest = {"rope": "settled", "gripper": "home"}
    drag = {"rope": "one vertex held", "move": "lift 46 mm"}
    return [
        Benchmark(
            name="mujoco_settle_at_rest", group="mujoco_physics", setup=_rest_setup(baseline=False),
            params={**rest, "steps": w_hold}, baseline="plain_settle_at_rest", batch=w_hold,
            throughput_items=1.0, throughput_unit="physics steps/s",
            description="scene.settle(max_time=2) on the settled rope, per physics step: mj_step, vertex speeds, "
                        "fault checks every 10 steps; stops after the 0.1 s hold",
        ),
        Benchmark(
            name="plain_settle_at_rest", group="mujoco_physics", setup=_rest_setup(baseline=True),
            params={**rest, "steps": w_hold}, batch=w_hold, throughput_items=1.0, throughput_unit="physics steps/s",
            description="baseline: mj_step + max vertex speed per step until the same hold",
        ),
        Benchmark(
            name="mujoco_move_holding", group="mujoco_physics", setup=_drag_setup(baseline=False),
            params={**drag, "steps": lift_steps}, baseline="plain_drag_holding", batch=lift_steps,
            throughput_items=1.0, throughput_unit="physics steps/s",
            description="robot.move_to(pose) holding a rope vertex, per physics step: IK, trajectory, mocap pose "
                        "per step, mj_step, fault checks every 10 steps",
        ),
        Benchmark(
            name="plain_drag_holding", group="mujoco_physics", setup=_drag_setup(baseline=True),
            params={**drag, "steps": lift_steps}, batch=lift_steps, throughput_items=1.0,
            throughput_unit="physics steps/s",
            description="baseline: the same precomputed mocap waypoints, set + mj_step per step",
        ),
    ]


# ------------------------------------------------------------------------------------------- rendering


@dataclass
class Camera:
    """A framework scene, a framework renderer and a plain script at one image size, and a settled state."""

    scene: MujocoRopeScene
    renderer: OffscreenRenderer
    plain: PlainScript
    at_rest: FloatArray


@functools.cache
def camera_world(width: int, height: int) -> Camera:
    """The spec's scene at ``width x height``, reset to the benchmark scenario, and its plain script."""
    w = world()
    if (width, height) == (w.scene.config.camera.width, w.scene.config.camera.height):
        scene, plain, at_rest = w.scene, w.plain, w.steps[0].before
    else:
        params = w.pipeline.resolved.configs["simulator"].model_dump()
        params["scene"]["camera"].update(width=width, height=height)
        simulator = MujocoSimulator(params)
        made = simulator.create_scene(seed=spawn_seed(w.pipeline.seed, "scene"))
        assert isinstance(made, MujocoRopeScene)
        scene = made
        scene.reset(seed=w.scenario.seed, scenario=w.scenario)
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
        flex, objtype = scene.rope_model.flex_id, int(mujoco.mjtObj.mjOBJ_FLEX)
        mujoco.mj_forward(scene.model, scene.data)
        mujoco.mj_forward(plain.m, plain.d)
        observation = scene.observe()
        rgb, mask = plain.observe()
        truth = observation.ground_truth
        assert truth is not None and truth.rope_mask is not None
        if not (np.array_equal(rgb, observation.image().rgb) and np.array_equal(mask, truth.rope_mask)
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
            params = {"width": width, "height": height, "shadows": False}
            out.append(Benchmark(
                name=f"mujoco_{what}_{tag}", group="mujoco_render",
                setup=_render_setup(width, height, what, baseline=False), params=params,
                baseline=f"plain_{what}_{tag}", throughput_items=1.0, throughput_unit="frames/s", description=text,
            ))
            out.append(Benchmark(
                name=f"plain_{what}_{tag}", group="mujoco_render",
                setup=_render_setup(width, height, what, baseline=True), params=params,
                throughput_items=1.0, throughput_unit="frames/s", description=plain_text,
            ))
    return out


def benchmarks() -> list[Benchmark]:
    """Every benchmark of this module, grouped, each baseline right after what it is compared with."""
    return [*_decision_benchmarks(), *_physics_benchmarks(), *_render_benchmarks()]
