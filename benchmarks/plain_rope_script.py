"""The engine-free half of the plain rope scripts, and how the simulator benchmarks replay and check them.

``bench_mujoco`` and ``bench_pybullet`` each time ``Pipeline.act`` of an example spec next to a
plain script that does the same pick and drop with the engine's own API. What does not depend on
the engine lives here, once:

* the plain perception both scripts (and ``bench_foundation``'s OpenCV baseline) run: grey, blur,
  inverse Otsu, open, close, largest component (:func:`otsu_rope_mask`), skeleton, reshape-mean
  grid (:func:`reshape_mean_grid`);
* :class:`PlainRopeScript`: the loop of a plain script (straight gripper moves with the "still"
  shortcut, pick and drop, settle, observe, perceive) over a few engine hooks;
* :class:`World`: the spec's pipeline, its recorded oracle decision steps (:func:`record_world`)
  and the plain script, with the sequences both sides time and the check that they agree;
* the decision-step benchmark pair of each engine (:func:`decision_step_benchmarks`).

Everything here uses numpy, OpenCV, scikit-image, manipipe's core and the rope task package only (no engine
import).
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Generic, Protocol, Self, TypeVar

import cv2
import numpy as np
from numpy.typing import NDArray
from skimage.morphology import skeletonize

from benchmarks.common import Benchmark, Prepared, benchmark_with_baseline
from manipipe.core.interfaces.simulator import Simulator
from manipipe.core.pipeline import Pipeline
from manipipe.core.protocols import evaluation_scenarios
from manipipe.core.scenes.description import SceneDescription
from manipipe.core.seeding import spawn_rng, spawn_seed
from manipipe.core.spec import load_spec
from manipipe.core.types import FloatArray, Observation, Scenario
from manipipe.plugins.tasks.rope_reshape.scene import build_scene
from manipipe.plugins.tasks.rope_reshape.scene_config import RopeOnTableConfig
from manipipe.plugins.tasks.rope_reshape.state import RopeState
from manipipe.plugins.tasks.rope_reshape.task import SETTLE_TIME  # re-exported for the engine modules

__all__ = [
    "DECISION_STEPS",
    "ROOT",
    "SCENARIO_INDEX",
    "SETTLE_TIME",
    "SIZES",
    "Constants",
    "Decision",
    "PlainFrame",
    "PlainRopeScript",
    "RecordedStep",
    "World",
    "decision_step_benchmarks",
    "ellipse_kernel",
    "otsu_rope_mask",
    "quat_yaw",
    "record_world",
    "reshape_mean_grid",
    "straight_line",
    "wrap_angle",
    "yaw_quat",
]

ROOT = Path(__file__).resolve().parents[1]
"""The repository root (the example specs are under ``ROOT / "examples"``)."""
SIZES: tuple[tuple[int, int], ...] = ((960, 600), (320, 200))
"""Image sizes ``(width, height)``: the spec's camera and a small one; both divide into the 10x16 grid."""
SCENARIO_INDEX = 0
"""Which evaluation scenario of the spec the decision steps come from."""
DECISION_STEPS = 3
"""Oracle decision steps recorded from the scenario's reset; one timed call runs all of them (``batch``)."""

StateT = TypeVar("StateT")
"""An engine's saved simulator state, what a recorded step starts from."""


class RopeScene(Protocol):
    """What the shared code uses of an engine's rope scene."""

    @property
    def config(self) -> SceneDescription:
        """The backend-neutral scene description the engine compiled."""
        ...

    def reset(self, *, seed: int, scenario: Scenario | None = None) -> Observation:
        """Put the scene into the scenario's initial configuration."""
        ...

    def vertices(self) -> FloatArray:
        """The rope's vertices, ``(N, 3)`` metres."""
        ...


SceneT = TypeVar("SceneT", bound=RopeScene)
"""An engine's rope scene."""


# ----------------------------------------------------------------------------------------- gripper poses


def yaw_quat(yaw: float) -> FloatArray:
    """The quaternion ``(w, x, y, z)`` of a rotation by ``yaw`` about world z (the expressions manipipe's Pose uses)."""
    half = 0.5 * yaw
    return np.array([np.cos(half), 0.0, 0.0, np.sin(half)])


def quat_yaw(quat: FloatArray) -> float:
    """The yaw of a quaternion ``(w, x, y, z)``."""
    w, x, y, z = (float(c) for c in quat)
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped into ``[-pi, pi)``."""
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

    @classmethod
    def of_framework(cls, pipeline: Pipeline, state: RopeState, action: int) -> Decision:
        """The framework's grasp and release for ``action`` (what its act() computes first)."""
        grasp = pipeline.representation.grasp_target(state, action)
        release = pipeline.release_rule.release(state=state, grasp=grasp)
        if grasp.world is None:
            raise RuntimeError(f"action {action} has no grasp point")
        return cls(grasp=np.array(grasp.world, dtype=np.float64), grasp_yaw=float(grasp.angle),
                   release=None if release.world is None else np.array(release.world, dtype=np.float64),
                   release_yaw=float(grasp.angle + release.rotation))


@dataclass(frozen=True, kw_only=True)
class Constants:
    """The numbers a plain script needs, read from the spec's resolved configs at build time."""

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

    @classmethod
    def of_framework(cls, scene: Any, pipeline: Pipeline, **engine_constants: Any) -> Self:
        """The constants of ``pipeline``'s configs and its engine scene (``settings``, ``config``).

        Args:
            scene: the pipeline's MuJoCo or PyBullet rope scene.
            pipeline: the framework pipeline of the spec.
            **engine_constants: the fields a subclass adds for its engine.

        Raises:
            RuntimeError: when the spec asks for something the plain scripts do not implement.
        """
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
        return cls(
            timestep=dt, speed=config.gripper.speed, yaw_speed=settings.yaw_speed, reach=config.gripper.reach,
            approach=pick.approach_height, clearance=pick.clearance, settle_velocity=config.settle.velocity,
            settle_hold=max(1, math.ceil(config.settle.hold / dt - 1e-9)), settle_time=SETTLE_TIME,
            rows=representation.rows, cols=representation.cols, grid_threshold=representation.grid_threshold,
            blur=perception.blur_kernel, open_kernel=perception.open_kernel, close_kernel=perception.close_kernel,
            **engine_constants,
        )


def straight_line(start: FloatArray, start_yaw: float, goal: FloatArray, goal_yaw: float,
                  constants: Constants) -> tuple[FloatArray, FloatArray]:
    """Gripper positions and yaws, one per timestep, of a straight move (and shortest turn) to ``goal``.

    Args:
        start: ``(3,)`` position the move starts from.
        start_yaw: yaw the move starts from.
        goal: ``(3,)`` position the move ends at.
        goal_yaw: yaw asked for at the end (wrapped as a top-down pose holds it).
        constants: the gripper's speed and yaw speed and the physics timestep.

    Returns:
        ``(steps + 1, 3)`` positions and ``(steps + 1,)`` yaws, the start first, the goal last.
    """
    delta = goal - start
    turn = wrap_angle(wrap_angle(quat_yaw(yaw_quat(goal_yaw))) - start_yaw)  # the yaw a top-down pose holds
    duration = max(float(np.linalg.norm(delta)) / constants.speed, abs(turn) / constants.yaw_speed)
    steps = max(1, math.ceil(duration / constants.timestep - 1e-9))
    s = np.arange(steps + 1) / steps
    positions = start + s[:, None] * delta
    yaws = (start_yaw + s * turn + math.pi) % (2.0 * math.pi) - math.pi
    return positions, yaws


# ------------------------------------------------------------------------------------- plain perception


def ellipse_kernel(size: int) -> NDArray[np.uint8]:
    """OpenCV's elliptic structuring element of ``size x size`` pixels (the threshold plugin's kernel)."""
    return np.asarray(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)), dtype=np.uint8)


def otsu_rope_mask(rgb: NDArray[np.uint8], *, blur: int, open_kernel: NDArray[np.uint8],
                   close_kernel: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """The plain OpenCV segmentation of a dark rope: no validation, no contrast checks.

    Grey, ``blur x blur`` Gaussian blur, inverse Otsu, opening, closing, the largest 8-connected
    component.

    Args:
        rgb: ``(H, W, 3)`` image.
        blur: Gaussian kernel size (odd).
        open_kernel: structuring element of the opening.
        close_kernel: structuring element of the closing.

    Returns:
        The ``(H, W)`` rope mask.
    """
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    gray = cv2.GaussianBlur(gray, (blur, blur), 0)
    _, fg = cv2.threshold(gray, 0, 1, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU)
    fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, open_kernel)
    fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, close_kernel)
    n_labels, labels, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
    largest = 1 + int(np.argmax(stats[1:n_labels, cv2.CC_STAT_AREA]))
    mask: NDArray[np.bool_] = labels == largest
    return mask


def reshape_mean_grid(mask: NDArray[np.bool_], rows: int, cols: int, threshold: float) -> NDArray[np.uint8]:
    """Plain spatial grid for sizes that divide: window means by reshape, then threshold."""
    h, w = mask.shape
    means = mask.reshape(rows, h // rows, cols, w // cols).mean(axis=(1, 3))
    grid: NDArray[np.uint8] = (means >= threshold).astype(np.uint8)
    return grid


# ------------------------------------------------------------------------------------ the plain script


@dataclass
class PlainFrame:
    """What a plain script sees after a decision step."""

    rgb: NDArray[np.uint8]
    mask: NDArray[np.bool_]
    rope: NDArray[np.bool_]
    skeleton: NDArray[np.bool_]
    grid: NDArray[np.uint8]


class PlainRopeScript(abc.ABC, Generic[StateT]):
    """The rope pick-and-drop loop of a plain script, over the engine hooks a subclass supplies.

    It mirrors the framework's physics step for step, shortcuts included: the gripper moves in a
    straight line one timestep at a time at ``gripper.speed`` (and ``yaw_speed``); while it holds
    nothing, a move stops being stepped once every rope vertex has been slower than the settle
    velocity for the hold time (the gripper jumps to the move's end); going home is a jump; the
    settle stops after the same hold, or after ``SETTLE_TIME``. What it leaves out: health checks,
    result objects, validation, the ordered key-point path.

    Args:
        constants: the numbers of the spec.
    """

    def __init__(self, constants: Constants) -> None:
        self.c = constants
        self.open_k = ellipse_kernel(constants.open_kernel)
        self.close_k = ellipse_kernel(constants.close_kernel)
        self.physics_steps = 0

    # -------------------------------------------------------------- engine hooks
    @abc.abstractmethod
    def restore(self, state: StateT) -> None:
        """Put the engine back in a recorded state."""

    @abc.abstractmethod
    def step(self) -> None:
        """One physics step (counted in ``physics_steps``)."""

    @abc.abstractmethod
    def vertices(self) -> FloatArray:
        """The rope's vertices, ``(N, 3)`` metres."""

    @abc.abstractmethod
    def fastest(self) -> float:
        """The speed of the rope's fastest vertex (m/s)."""

    @abc.abstractmethod
    def holding(self) -> bool:
        """Whether the gripper holds a rope vertex."""

    @abc.abstractmethod
    def waypoints(self, goal: FloatArray, goal_yaw: float) -> NDArray[np.float64]:
        """Gripper poses of a straight move to ``goal``, one row per timestep (see :func:`straight_line`)."""

    @abc.abstractmethod
    def set_gripper(self, waypoint: NDArray[np.float64]) -> None:
        """Put the gripper at one row of :meth:`waypoints`."""

    def skip_to(self, waypoint: NDArray[np.float64], skipped_steps: int) -> None:
        """Jump the gripper to a move's last waypoint, ``skipped_steps`` timesteps early (the still shortcut)."""
        del skipped_steps  # an engine whose clock counts them advances it here
        self.set_gripper(waypoint)

    @abc.abstractmethod
    def grasp(self) -> int | None:
        """Attach the rope vertex nearest the fingers, if within reach; its index, or None."""

    @abc.abstractmethod
    def release(self) -> None:
        """Let go of the held vertex (nothing when none is held)."""

    @abc.abstractmethod
    def go_home(self) -> None:
        """Jump the gripper to its home pose."""

    @abc.abstractmethod
    def observe(self) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
        """The camera's RGB frame and the rope's segmentation mask."""

    # -------------------------------------------------------------- the loop
    def move(self, goal: FloatArray, goal_yaw: float) -> None:
        """Move the gripper to ``goal``, stepping physics every timestep (see the class doc)."""
        waypoints = self.waypoints(goal, goal_yaw)
        steps = len(waypoints) - 1
        holding = self.holding()
        hold, velocity = self.c.settle_hold, self.c.settle_velocity
        still = 0
        for k in range(1, steps + 1):
            if not holding and still >= hold:
                self.skip_to(waypoints[-1], steps - k + 1)
                break
            self.set_gripper(waypoints[k])
            self.step()
            if not holding:
                still = still + 1 if self.fastest() < velocity else 0

    def settle(self) -> None:
        """Step physics until every vertex has been still for the hold time, or for ``settle_time``."""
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
        self.go_home()
        self.settle()
        return held

    def perceive(self, rgb: NDArray[np.uint8]) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.uint8]]:
        """Grey, blur, inverse Otsu, open, close, largest component, skeleton, grid (no ordering, no checks)."""
        c = self.c
        rope = otsu_rope_mask(rgb, blur=c.blur, open_kernel=self.open_k, close_kernel=self.close_k)
        skeleton = np.asarray(skeletonize(rope), dtype=np.bool_)  # type: ignore[no-untyped-call]
        return rope, skeleton, reshape_mean_grid(rope, c.rows, c.cols, c.grid_threshold)

    def decision_step(self, decision: Decision) -> PlainFrame:
        """Pick and drop, settle, observe, perceive."""
        self.pick_and_drop(decision)
        rgb, mask = self.observe()
        rope, skeleton, grid = self.perceive(rgb)
        return PlainFrame(rgb=rgb, mask=mask, rope=rope, skeleton=skeleton, grid=grid)


ScriptT = TypeVar("ScriptT", bound=PlainRopeScript[Any])
"""An engine's plain script."""


# -------------------------------------------------------------------------------------------- the world


@dataclass
class RecordedStep(Generic[StateT]):
    """One recorded framework decision step."""

    state: RopeState
    action: int
    before: StateT
    """The engine state it starts from."""
    decision: Decision
    vertices: FloatArray
    """Rope vertices after the step (the continuous run)."""
    sim_time: float


@dataclass
class World(abc.ABC, Generic[SceneT, StateT, ScriptT]):
    """The framework pipeline of an example spec, its recorded oracle steps and the plain script.

    A subclass sets ``vertex_tolerance_m``, says how the framework's scene goes back to a recorded
    state (:meth:`restore_framework`) and may compare more of the two engines' states
    (:meth:`engine_differences`, :meth:`stepped_facts`).
    """

    pipeline: Pipeline
    scene: SceneT
    scenario: Scenario
    steps: list[RecordedStep[StateT]]
    constants: Constants
    plain: ScriptT
    check: dict[str, Any] = field(default_factory=dict)

    vertex_tolerance_m: ClassVar[float]
    """How far (m) the plain script's rope vertices may be from the framework's after a decision step."""

    @abc.abstractmethod
    def restore_framework(self, state: StateT) -> None:
        """Put the framework's scene back in a recorded state (gripper open, at home)."""

    def engine_differences(self) -> tuple[list[str], dict[str, float]]:
        """After a decision step on both sides: what else differs, and engine-specific differences to report.

        Returns:
            Problems (each fails the check) and named differences (the check reports each one's maximum).
        """
        return [], {}

    def stepped_facts(self, physics_steps: list[int]) -> dict[str, Any]:
        """Facts about the physics steps of each decision step, for the check's info."""
        del physics_steps
        return {}

    def has_camera_size(self, width: int, height: int) -> bool:
        """Whether the recorded scene's camera renders ``width x height`` images."""
        return (width, height) == (self.scene.config.camera.width, self.scene.config.camera.height)

    def scene_with_camera(self, simulator_type: Callable[[dict[str, Any]], Simulator], width: int,
                          height: int) -> SceneT:
        """A new scene of the spec's simulator with a ``width x height`` camera, reset to the scenario.

        The spec's simulator params and its task's scene params (``task.params.scene``) with only
        the camera's image size changed, compiled with the spec's scene seed.
        """
        scene_params = getattr(self.pipeline.resolved.configs["task"], "scene", None)
        if not isinstance(scene_params, RopeOnTableConfig):
            raise RuntimeError(f"the spec's task.params.scene is a {type(scene_params).__name__}, not a rope scene")
        params = scene_params.model_dump()
        params["camera"].update(width=width, height=height)
        simulator = simulator_type(self.pipeline.resolved.configs["simulator"].model_dump())
        made = build_scene(simulator, params, seed=spawn_seed(self.pipeline.seed, "scene"))
        assert isinstance(made, type(self.scene))
        made.reset(seed=self.scenario.seed, scenario=self.scenario)
        return made

    def framework_sequence(self) -> None:
        """The recorded decision steps through ``Pipeline.act``, each from its recorded state."""
        pipeline, goal = self.pipeline, self.scenario.goal
        for index, step in enumerate(self.steps):
            self.restore_framework(step.before)
            pipeline.act(step.state, step.action, goal, step=index)

    def plain_sequence(self) -> None:
        """The same decision steps through the plain script, each from the same recorded state."""
        plain = self.plain
        for step in self.steps:
            plain.restore(step.before)
            plain.decision_step(step.decision)

    def check_decision_steps(self) -> dict[str, Any]:
        """Run every recorded step on both sides from its recorded state and compare (once per process).

        Raises:
            RuntimeError: when the framework does not repeat its own continuous run, or the plain
                script's rope state, frames, masks or grid differ from the framework's.
        """
        if self.check:
            return self.check
        pipeline, scene, plain = self.pipeline, self.scene, self.plain
        worst_repeat = worst_plain = 0.0
        worst_engine: dict[str, float] = {}
        physics_steps = []
        for index, step in enumerate(self.steps):
            self.restore_framework(step.before)
            observation, _, next_state, _ = pipeline.act(step.state, step.action, self.scenario.goal, step=index)
            assert isinstance(next_state, RopeState)
            framework_vertices = scene.vertices()
            worst_repeat = max(worst_repeat, float(np.abs(framework_vertices - step.vertices).max()))
            plain.restore(step.before)
            plain.physics_steps = 0
            frame = plain.decision_step(step.decision)
            physics_steps.append(plain.physics_steps)
            worst_plain = max(worst_plain, float(np.abs(plain.vertices() - framework_vertices).max()))
            problems, differences = self.engine_differences()
            for name, difference in differences.items():
                worst_engine[name] = max(worst_engine.get(name, 0.0), difference)
            problems += _frame_problems(frame, observation, next_state)
            if problems:
                raise RuntimeError(f"decision step {index}: the plain script disagrees with the framework: "
                                   + "; ".join(problems))
        if worst_repeat > 0.0 or worst_plain > self.vertex_tolerance_m:
            raise RuntimeError(f"rope vertices differ: restored framework vs its continuous run {worst_repeat:.3g} m, "
                               f"plain vs framework {worst_plain:.3g} m (tolerance {self.vertex_tolerance_m:g} m)")
        self.check = {
            "decision_steps": len(self.steps),
            "actions": [s.action for s in self.steps],
            "physics_steps": physics_steps,
            **self.stepped_facts(physics_steps),
            "sim_time_s": [round(s.sim_time, 3) for s in self.steps],
            "max_vertex_diff_m": worst_plain,
            **worst_engine,
            "frames_masks_grids_equal": True,
        }
        return self.check


WorldT = TypeVar("WorldT", bound=World[Any, Any, Any])


def _frame_problems(frame: PlainFrame, observation: Observation, next_state: RopeState) -> list[str]:
    """How the plain script's frame, mask, rope mask and grid differ from the framework's."""
    truth = observation.ground_truth
    assert truth is not None and truth.cable_mask is not None and next_state.current_mask is not None
    problems = []
    if not np.array_equal(frame.rgb, observation.image().rgb):
        problems.append("RGB frames differ")
    if not np.array_equal(frame.mask, truth.cable_mask):
        problems.append("segmentation masks differ")
    if not np.array_equal(frame.rope, next_state.current_mask):
        problems.append("perceived rope masks differ")
    if not np.array_equal(frame.grid, next_state.current_grid):
        problems.append("grids differ")
    return problems


def record_world(
    world_type: Callable[..., WorldT],
    spec_file: Path,
    scene_type: type[SceneT],
    *,
    policy_stream: str,
    save_state: Callable[[SceneT, int], StateT],
    constants: Callable[[SceneT, Pipeline], Constants],
    plain: Callable[[SceneT, Constants], ScriptT],
) -> WorldT:
    """Build the spec's pipeline, record its oracle steps from a reset, build the plain script.

    Args:
        world_type: the engine's :class:`World` subclass.
        spec_file: the example spec.
        scene_type: the engine's rope scene class the spec should build.
        policy_stream: the name of the oracle's random stream (``spawn_rng(seed, policy_stream, "policy")``).
        save_state: ``save_state(scene, index)``: the engine state decision step ``index`` starts from.
        constants: the plain script's constants of the scene and pipeline.
        plain: a plain script for the scene and constants.

    Returns:
        The world of ``DECISION_STEPS`` recorded steps from the reset to scenario ``SCENARIO_INDEX``.
    """
    resolved = load_spec(spec_file)
    pipeline = Pipeline(resolved)
    scenario = evaluation_scenarios(pipeline, resolved.spec.evaluate)[SCENARIO_INDEX]
    _, _, state = pipeline.reset(scenario)
    scene = pipeline.scene
    if not isinstance(scene, scene_type) or not isinstance(state, RopeState):
        raise RuntimeError(f"{spec_file.name} should build a {scene_type.__name__} and RopeStates")
    rng = spawn_rng(resolved.spec.seed, policy_stream, "policy")
    steps: list[RecordedStep[StateT]] = []
    for index in range(DECISION_STEPS):
        action = pipeline.policy.act(state, rng=rng, explore=False)
        before = save_state(scene, index)
        decision = Decision.of_framework(pipeline, state, action)
        _, _, next_state, record = pipeline.act(state, action, scenario.goal, step=index)
        if record.fault is not None or record.void_grasp or record.perception_failed:
            raise RuntimeError(f"recorded step {index} is not a clean pick and drop: {record.to_json()}")
        assert isinstance(next_state, RopeState)
        steps.append(RecordedStep(state=state, action=action, before=before, decision=decision,
                                  vertices=scene.vertices(), sim_time=record.sim_time))
        state = next_state
    scene_constants = constants(scene, pipeline)
    return world_type(pipeline=pipeline, scene=scene, scenario=scenario, steps=steps, constants=scene_constants,
                      plain=plain(scene, scene_constants))


# ------------------------------------------------------------------------------------------- benchmarks


def _decision_step_setup(world: Callable[[], World[Any, Any, Any]], *,
                         baseline: bool) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        del rng  # the spec's seeds make everything deterministic
        w = world()
        info = dict(w.check_decision_steps())
        return Prepared(w.plain_sequence if baseline else w.framework_sequence, info)

    return setup


def decision_step_benchmarks(engine: str, spec_file: Path, world: Callable[[], World[Any, Any, Any]], *,
                             plain_work: str, where: str = "") -> list[Benchmark]:
    """``Pipeline.act`` of ``spec_file`` per decision step next to the engine's plain script.

    Args:
        engine: ``"mujoco"`` or ``"pybullet"``: the names' and the group's prefix, and the API the
            plain script uses.
        spec_file: the example spec of ``world``.
        world: the engine module's (cached) :class:`World`.
        plain_work: what the plain script does the same, e.g. ``"the same mocap waypoints, step
            counts, settle and two renders"``.
        where: words after "per decision step" in the framework row's description (``" on PyBullet"``).

    Returns:
        The pair in group ``<engine>_decision_step``, at the spec's camera size.
    """
    width, height = SIZES[0]
    tag = f"{width}x{height}"
    params = {"width": width, "height": height, "rows": 10, "cols": 16, "spec": spec_file.relative_to(ROOT).as_posix(),
              "steps": DECISION_STEPS}
    return benchmark_with_baseline(
        name=f"{engine}_pipeline_act_{tag}", baseline_name=f"plain_{engine}_step_{tag}",
        group=f"{engine}_decision_step", setup=_decision_step_setup(world, baseline=False),
        baseline_setup=_decision_step_setup(world, baseline=True),
        description=f"Pipeline.act(state, action, goal) per decision step{where}: grasp target, projection release, "
                    "pick and drop, go home, settle, health, observe (RGB + mask + ground truth), threshold "
                    "perception, grid_path state, reward",
        baseline_description=f"baseline: {plain_work} with the {engine} API, then Otsu + open/close + largest "
                             "component + skeletonize + reshape-mean grid (no key-point ordering, no checks)",
        params={**params, "policy": "oracle"}, baseline_params=params, batch=DECISION_STEPS, throughput_items=1.0,
        throughput_unit="steps/s",
    )
