"""The data that flows between components: observations, percepts, states, actions, results.

All containers are frozen dataclasses holding numpy arrays. Pixel coordinates are ``(u, v)``
(column, row) floats; world coordinates are metres in the simulator's world frame, whose table
plane is horizontal at ``z = table_height``.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from .camera import CameraModel

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, kw_only=True)
class Pose:
    """A position (metres) and an orientation as a unit quaternion ``(w, x, y, z)``."""

    position: FloatArray
    quaternion: FloatArray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))

    @classmethod
    def from_xyz_yaw(cls, x: float, y: float, z: float, yaw: float = 0.0) -> Pose:
        """A pose at ``(x, y, z)`` rotated by ``yaw`` radians about the world z axis."""
        half = 0.5 * yaw
        return cls(position=np.array([x, y, z], dtype=float),
                   quaternion=np.array([np.cos(half), 0.0, 0.0, np.sin(half)]))

    @property
    def yaw(self) -> float:
        """Rotation about the world z axis (radians), exact for pure-yaw poses."""
        w, x, y, z = (float(c) for c in self.quaternion)
        return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


@dataclass(frozen=True, kw_only=True)
class CameraImage:
    """One rendered or captured camera frame with the camera that took it."""

    rgb: NDArray[np.uint8]
    camera: CameraModel
    depth: FloatArray | None = None


@dataclass(frozen=True, kw_only=True)
class GroundTruth:
    """Privileged simulator state: for oracles, demonstrators and evaluation, never a learner's state.

    Attributes:
        cable_vertices: ``(N, 3)`` world positions of the cable's vertices, in order along it.
        cable_mask: ``(H, W)`` ground-truth cable mask of the default camera (segmentation render).
        object_poses: poses of named rigid objects.
        object_masks: ``(H, W)`` masks of the default camera per group of rigid objects (the objects'
            ``group``, e.g. every distractor cable), from the same segmentation render; groups without
            a visible pixel map to an empty mask; objects without a group have none.
        extras: anything else a backend exposes (contacts, velocities, ...).
    """

    cable_vertices: FloatArray | None = None
    cable_mask: BoolArray | None = None
    object_poses: Mapping[str, Pose] = field(default_factory=dict)
    object_masks: Mapping[str, BoolArray] = field(default_factory=dict)
    extras: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class SensorSeries:
    """Sensor readings sampled at a fixed period since the scene's last reset (the oldest dropped past its history).

    Attributes:
        times: ``(T,)`` simulated times of the samples (s), increasing.
        values: each sensor's ``(T,)`` readings at those times (a ray sensor reads -1 when it sees nothing).
        rays: each ray sensor's geometry, as a camera image carries its camera: ``(7,)`` origin (m), unit
            direction and range (m).
    """

    times: FloatArray
    values: Mapping[str, FloatArray] = field(default_factory=dict)
    rays: Mapping[str, FloatArray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.times)


@dataclass(frozen=True, kw_only=True)
class Observation:
    """What a scene shows after a step: camera frames, sensor readings and privileged ground truth.

    ``table_height`` is z*, the height of the work plane in the world frame (pixel <-> plane).
    ``sensor_history`` holds the sampled time series of the sensors when the scene samples them
    (:class:`~manipipe.core.scenes.description.SensorSampling`). ``controller`` is what the robot's
    controller reports after the last decision (its program's phase, the waypoint it stands at,
    what its gripper holds: the task's :attr:`Execution.controller`); empty when it reports nothing.
    """

    images: Mapping[str, CameraImage] = field(default_factory=dict)
    sensors: Mapping[str, FloatArray] = field(default_factory=dict)
    ground_truth: GroundTruth | None = None
    table_height: float = 0.0
    time: float = 0.0
    sensor_history: SensorSeries | None = None
    controller: Mapping[str, Any] = field(default_factory=dict)

    def image(self, name: str | None = None) -> CameraImage:
        """The frame of camera ``name``, or of the first camera when ``name`` is None."""
        from .errors import InvalidInputError

        if not self.images:
            raise InvalidInputError("the observation has no camera image")
        if name is None:
            return next(iter(self.images.values()))
        if name not in self.images:
            raise InvalidInputError(f"no camera named {name!r}; cameras: {', '.join(self.images)}")
        return self.images[name]


@dataclass(frozen=True, kw_only=True)
class Percept:
    """The result of perception.

    For images: the object's binary mask and its ordered key-point path in pixels, whose first and
    last points are the end points (A and B). For proximity sensors: named ``features`` (object
    speed, lateral alignment, shape class). ``found`` is False, with a ``reason``, when perception
    saw nothing usable; that is a result, not an exception.
    """

    found: bool
    reason: str = ""
    mask: BoolArray | None = None
    path: FloatArray | None = None
    image_size: tuple[int, int] | None = None
    features: Mapping[str, float | int | str] = field(default_factory=dict)

    @property
    def endpoints(self) -> tuple[FloatArray, FloatArray] | None:
        """The two end points ``(A, B)`` of the path, or None without a path."""
        if self.path is None or len(self.path) == 0:
            return None
        return self.path[0], self.path[-1]


@dataclass(frozen=True, kw_only=True)
class Goal:
    """What a task asks for; ``name`` identifies it in reports."""

    name: str


@dataclass(frozen=True, kw_only=True)
class ShapeGoal(Goal):
    """A target shape of a deformable body as an ordered key-point path on the work plane (metres).

    Attributes:
        points: ``(m, 2)`` ordered key points on the table plane.
        family: the library family the shape belongs to ("" when none).
        mask: the target as the scene's camera sees it, perceived from an image of the body laid out
            in this shape (a *collected* target, as the paper collected its 30 targets from the real
            body); a representation uses it instead of drawing ``points``. None: drawn.
        true_mask: the simulator's own mask of the body laid out in this shape (privileged: for a
            task that scores success on the true state rather than the perceived one). None: unknown.
    """

    points: FloatArray
    family: str = ""
    mask: BoolArray | None = None
    true_mask: BoolArray | None = None


@dataclass(frozen=True, kw_only=True)
class GoalContext:
    """What a task needs from the scene to make goals that are reachable in it."""

    cable_length: float | None = None
    workspace: tuple[float, float, float, float] | None = None
    camera: CameraModel | None = None
    table_height: float = 0.0
    perception: Any = None
    """The pipeline's Perception component, for goals given as images (None when there is none)."""
    scene: Any = None
    """The pipeline's live Scene, for tasks that collect goals from the simulated world (None without one)."""
    seed: int = 0
    """The run's master seed (tasks derive the seeds of what they simulate for goals from it)."""
    stream: str = ""
    """Which goal set is made: ``train`` or ``evaluate-<seed>`` (tasks keep the streams' draws apart)."""


@dataclass(frozen=True, kw_only=True)
class State:
    """A decision state.

    Attributes:
        values: the learner's whole view (an integer grid for a grid representation, a small integer array
            for a discrete task); learners must use nothing else.
        valid_actions: optional flat boolean mask over the action space (True where an action is
            not known to be void), for heuristics and masked exploration.
        features: optional named planes shaped like ``values`` that the representation derives from what
            it sees (e.g. ``grid_path``'s release offsets): further input a learner may be told to use
            (the ``dqn``'s ``input_features``); empty unless the representation is asked for them.
    """

    values: NDArray[Any]
    valid_actions: BoolArray | None = None
    features: Mapping[str, FloatArray] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class GraspTarget:
    """Where to grasp: the chosen action and the point it maps to.

    ``void`` is True when the action points at no part of the object (a void grasp, reward 0).
    """

    action: int
    cell: tuple[int, ...]
    pixel: FloatArray | None = None
    world: FloatArray | None = None
    angle: float = 0.0
    path_index: int | None = None
    void: bool = False


@dataclass(frozen=True, kw_only=True)
class ReleaseTarget:
    """Where (and at which gripper rotation) to let go."""

    pixel: FloatArray | None = None
    world: FloatArray | None = None
    angle: float = 0.0
    rotation: float = 0.0
    path_index: int | None = None


@dataclass(frozen=True, kw_only=True)
class Transition:
    """One decision step as a learner sees it.

    ``next_action`` is the action chosen in ``next_state`` (on-policy learners such as SARSA need
    it; None at the end of an episode). ``info`` carries what happened (void grasp, perception or
    simulator failure, the task's metrics).
    """

    state: State
    action: int
    reward: float
    next_state: State
    terminated: bool = False
    truncated: bool = False
    next_action: int | None = None
    info: Mapping[str, Any] = field(default_factory=dict)


class PlanStatus(enum.Enum):
    """Outcome of a planning request."""

    SOLVED = "solved"
    NO_IK_SOLUTION = "no_ik_solution"
    START_INVALID = "start_invalid"
    GOAL_INVALID = "goal_invalid"
    TIMEOUT = "timeout"
    FAILED = "failed"


@dataclass(frozen=True, kw_only=True)
class PlanResult:
    """A joint-space path from start to goal, or why there is none."""

    status: PlanStatus
    path: FloatArray | None = None
    planning_time: float = 0.0
    message: str = ""

    @property
    def solved(self) -> bool:
        """Whether a path was found."""
        return self.status is PlanStatus.SOLVED


@dataclass(frozen=True, kw_only=True)
class GripperResult:
    """What closing the gripper caught: ``attached`` names the body or cable vertex, or None."""

    attached: str | None
    message: str = ""


@dataclass(frozen=True, kw_only=True)
class PrimitiveResult:
    """Outcome of a motion primitive.

    Attributes:
        success: whether the primitive did what it is for (a pick that caught nothing fails).
        failure: a short machine-readable reason when it did not (``void_grasp``, ``no_path``,
            ``simulator_fault``, ...), with detail in ``message``.
        trajectory: the executed joint (or end-effector) waypoints, ``(K, dof)``.
        sim_time: simulated seconds the primitive took.
    """

    success: bool
    failure: str | None = None
    message: str = ""
    trajectory: FloatArray | None = None
    sim_time: float = 0.0
    info: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class ActionOutcome:
    """What one executed decision did, as the robot itself knows it (told to perception after each step).

    A robot knows where it grasped and released, and whether its gripper closed on nothing; a
    perception that remembers this can tell the object it acts on from look-alikes that never move
    (:meth:`~manipipe.core.interfaces.perception.Perception.observe_outcome`).

    Attributes:
        grasp: the grasp target the decision went for.
        release: the release target.
        results: each primitive the task ran, by name.
        void_grasp: a primitive reported a void grasp: the gripper closed where the object was seen and
            caught nothing (not a grasp the representation declined before anything ran).
        completed: primitives ran and every one succeeded: the object was taken to the release target.
    """

    grasp: GraspTarget
    release: ReleaseTarget
    results: Mapping[str, PrimitiveResult] = field(default_factory=dict)
    void_grasp: bool = False
    completed: bool = False


@dataclass(frozen=True, kw_only=True)
class Execution:
    """What a task's :meth:`~manipipe.core.interfaces.task.Task.execute` did for one decision.

    Attributes:
        results: each primitive it ran, by name, in the order run.
        sim_time: simulated seconds of everything it did (primitives, going home, waiting).
        fault: a simulator fault's reason (the step failed and the scene needs a reset), or None.
        controller: what the robot's controller reports afterwards (JSON values: its program's phase,
            the waypoint it stands at, the outcome of its last motion); the next observation carries it
            (:attr:`Observation.controller`), so perception and representation can read it.
    """

    results: Mapping[str, PrimitiveResult] = field(default_factory=dict)
    sim_time: float = 0.0
    fault: str | None = None
    controller: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class PublishedResult:
    """A published result a task's reports are set beside (a paper's table).

    Attributes:
        label: the row label in the report's evaluation table.
        short: the label of its points in figures.
        success_within: success rate (fraction) within each step budget.
        budget: the training transitions it took (a point on the training-budget figure), if known.
        failures: what the report's failures column shows for it.
        summary: one sentence: what it is and its numbers.
    """

    label: str
    short: str
    success_within: Mapping[int, float]
    budget: int | None = None
    failures: str = "-"
    summary: str = ""


@dataclass(frozen=True, kw_only=True)
class SceneHealth:
    """Whether the simulated state is sound (finite, not exploding); ``reason`` says why not."""

    ok: bool
    reason: str = ""


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """An episode's set-up: an initial configuration and a goal, with the seed that made them."""

    name: str
    goal: Goal
    initial: Goal | None = None
    seed: int = 0
