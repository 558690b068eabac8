"""Small, self-labelling, application-free inputs for contract checks.

The kit's default examples: a camera image of a thin dark curve (a cable, say) lying on a light
surface with its ground truth, the percept a perfect perception would give, a target shape, a few
generic decision states and transitions between them. Everything is drawn with numpy from a
seeded generator at small sizes (a 32x20 image by default), so a third party can run the kit with
nothing but manipipe installed.

A component whose inputs are of its own domain (a task's states, a release rule's grasps) defines
a classmethod ``contract_examples(rng)`` returning :class:`ContractExamples`; the checks then feed
it those instead.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..camera import CameraModel
from ..spaces import DiscreteSpace
from ..types import (
    BoolArray,
    CameraImage,
    FloatArray,
    Goal,
    GoalContext,
    GraspTarget,
    GroundTruth,
    Observation,
    Percept,
    ShapeGoal,
    State,
    Transition,
)

__all__ = [
    "CURVE_LENGTH",
    "DEFAULT_GRID",
    "STATE_LEVELS",
    "SURFACE_HEIGHT",
    "VECTOR_STATE_SIZE",
    "ContractExamples",
    "default_examples",
    "draw_polyline",
    "example_blank_observation",
    "example_camera",
    "example_curve_observation",
    "example_curve_world",
    "example_goal",
    "example_goal_context",
    "example_grasps",
    "example_percept",
    "example_states",
    "example_transitions",
]

SURFACE_HEIGHT = 0.0
"""Height (m) of the work surface the example camera looks down on."""

CURVE_LENGTH = 0.5
"""Length (m) of the example curve: its end points are 0.9 of it apart, the rest is its bend."""

STATE_LEVELS = 4
"""Generic state values are integers ``0 .. STATE_LEVELS - 1`` (0 = nothing in that cell)."""

DEFAULT_GRID = (10, 16)
"""The grid ``(rows, cols)`` of the default action space when a component has none of its own."""

VECTOR_STATE_SIZE = 4
"""How many integers a generic state holds when the action space is not a 2-D grid."""


@dataclass(frozen=True)
class ContractExamples:
    """Inputs the checks feed a component; each may be empty or None when it does not apply.

    Attributes:
        observation: A scene with the object in view (perception and representation checks).
        blank_observation: The same scene with nothing in it (perception must report not found).
        percept: What perception gives for ``observation``.
        goal: The goal a representation builds states for.
        states: Decision states (policy, release and task checks).
        action_space: The action space ``states`` are laid out for.
        grasps: The grasp to release in each of ``states``, in the same order (release checks).
    """

    observation: Observation | None = None
    blank_observation: Observation | None = None
    percept: Percept | None = None
    goal: Goal | None = None
    states: tuple[State, ...] = ()
    action_space: DiscreteSpace | None = None
    grasps: tuple[GraspTarget, ...] = ()


def example_camera(width: int = 32, height: int = 20) -> CameraModel:
    """An overhead camera 0.8 m above the surface whose view spans about 0.8 m x 0.5 m."""
    return CameraModel.look_at(eye=(0.0, 0.0, SURFACE_HEIGHT + 0.8), target=(0.0, 0.0, SURFACE_HEIGHT),
                               width=width, height=height, fovy_deg=34.0)


def example_curve_world(rng: np.random.Generator, n: int = 24, *, length: float = CURVE_LENGTH) -> FloatArray:
    """A gently bent curve of about ``length`` metres on the surface, ``(n, 3)`` world points in order."""
    t = np.linspace(-0.5, 0.5, n)
    bend = rng.uniform(-0.08, 0.08)
    x = t * length * 0.9
    y = bend * np.cos(np.pi * t) + rng.uniform(-0.02, 0.02)
    return np.column_stack([x, y, np.full(n, SURFACE_HEIGHT)])


def draw_polyline(points_px: FloatArray, *, width: int, height: int, thickness_px: float) -> BoolArray:
    """Mask of the pixels whose centre ``(c + 0.5, r + 0.5)`` lies within ``thickness_px / 2`` of the polyline.

    Args:
        points_px: ``(n, 2)`` pixel points ``(u, v)`` in order, ``n >= 2``; they may lie outside the image.
        width: Image width in pixels.
        height: Image height in pixels.
        thickness_px: Line thickness in pixels.

    Returns:
        A ``(height, width)`` bool mask.
    """
    u = np.arange(width, dtype=np.float64)[None, :] + 0.5
    v = np.arange(height, dtype=np.float64)[:, None] + 0.5
    radius_squared = (thickness_px / 2.0) ** 2
    mask = np.zeros((height, width), dtype=bool)
    for start, end in itertools.pairwise(np.asarray(points_px, dtype=np.float64)):
        direction = end - start
        length_squared = float(direction @ direction)
        du, dv = u - start[0], v - start[1]
        if length_squared > 0.0:
            along = np.clip((du * direction[0] + dv * direction[1]) / length_squared, 0.0, 1.0)
        else:
            along = np.zeros((height, width))
        mask |= (du - along * direction[0]) ** 2 + (dv - along * direction[1]) ** 2 <= radius_squared
    return mask


def example_curve_observation(
    rng: np.random.Generator, *, width: int = 32, height: int = 20, length: float = CURVE_LENGTH
) -> tuple[Observation, FloatArray]:
    """A thin dark curve on a light, slightly noisy surface, with its ground truth.

    The ground truth holds the curve's ordered world points and its exact mask.

    Args:
        rng: Seeds the curve's bend and the image noise.
        width: Image width in pixels.
        height: Image height in pixels.
        length: Length of the curve in metres.

    Returns:
        The observation and the curve's ``(n, 2)`` pixel path.
    """
    camera = example_camera(width, height)
    world = example_curve_world(rng, length=length)
    path_px = camera.project(world)
    mask = draw_polyline(path_px, width=width, height=height, thickness_px=max(3.0, 0.12 * height))
    rgb = np.full((height, width, 3), 225, dtype=np.uint8)
    rgb = np.clip(rgb.astype(int) + rng.integers(-8, 9, size=rgb.shape), 0, 255).astype(np.uint8)
    rgb[mask] = (30, 30, 35)
    truth = GroundTruth(cable_vertices=world, cable_mask=mask)
    observation = Observation(images={"top": CameraImage(rgb=rgb, camera=camera)}, ground_truth=truth,
                              table_height=SURFACE_HEIGHT)
    return observation, path_px


def example_blank_observation(*, width: int = 32, height: int = 20) -> Observation:
    """The example surface with nothing on it."""
    camera = example_camera(width, height)
    rgb = np.full((height, width, 3), 225, dtype=np.uint8)
    return Observation(images={"top": CameraImage(rgb=rgb, camera=camera)}, table_height=SURFACE_HEIGHT)


def example_percept(observation: Observation, path_px: FloatArray) -> Percept:
    """The percept a perfect perception gives for an example curve observation: its mask and pixel path."""
    height, width = observation.image().rgb.shape[:2]
    mask = observation.ground_truth.cable_mask if observation.ground_truth is not None else None
    return Percept(found=True, mask=mask, path=path_px, image_size=(int(width), int(height)))


def example_goal(rng: np.random.Generator, *, length: float = CURVE_LENGTH) -> ShapeGoal:
    """A target shape: an example curve mirrored across the x axis and shifted 5 cm."""
    world = example_curve_world(rng, length=length)
    points = world[:, :2] * np.array([1.0, -1.0]) + np.array([0.0, 0.05])
    return ShapeGoal(name="contract_target", points=points, family="contract")


def example_goal_context(width: int = 320, height: int = 200) -> GoalContext:
    """What a task learns of a scene: the example camera, its surface and the rectangle of it in view."""
    camera = example_camera(width, height)
    corners = camera.pixel_to_plane(np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]]),
                                    plane_z=SURFACE_HEIGHT)
    workspace = (float(corners[:, 0].min()), float(corners[:, 0].max()),
                 float(corners[:, 1].min()), float(corners[:, 1].max()))
    return GoalContext(camera=camera, table_height=SURFACE_HEIGHT, workspace=workspace)


def example_states(rng: np.random.Generator, space: DiscreteSpace, count: int = 3) -> tuple[State, ...]:
    """``count`` generic states: integers in ``[0, STATE_LEVELS)`` and a mask of the actions that may act.

    On a 2-D grid action space (``DiscreteSpace.grid(rows, cols)``) the values are a ``(rows, cols)``
    grid and ``valid_actions`` marks its non-zero cells; otherwise the values are a vector of
    :data:`VECTOR_STATE_SIZE` integers and ``valid_actions`` a random mask. Every mask has at least
    one valid action.
    """
    grid = space.shape is not None and len(space.shape) == 2
    shape = space.shape if grid and space.shape is not None else (VECTOR_STATE_SIZE,)
    states = []
    for _ in range(count):
        values = rng.integers(0, STATE_LEVELS, size=shape).astype(np.uint8)
        valid = values.reshape(-1) > 0 if grid else rng.random(space.n) < 0.5
        if not valid.any():
            valid[int(rng.integers(space.n))] = True
        states.append(State(values=values, valid_actions=valid))
    return tuple(states)


def example_grasps(states: tuple[State, ...], space: DiscreteSpace, camera: CameraModel,
                   rng: np.random.Generator) -> tuple[GraspTarget, ...]:
    """One grasp per state: a random valid action, at its cell's centre in ``camera``'s image when on a grid.

    Off a grid the grasp is at the centre of the camera's view; either way the world point lies on
    the example surface.
    """
    grasps = []
    for state in states:
        valid = np.flatnonzero(state.valid_actions) if state.valid_actions is not None else np.arange(space.n)
        action = int(valid[rng.integers(valid.size)])
        cell = space.unravel(action)
        if space.shape is not None and len(space.shape) == 2:
            rows, cols = space.shape
            pixel = np.array([(cell[1] + 0.5) * camera.width / cols, (cell[0] + 0.5) * camera.height / rows])
        else:
            pixel = np.array([camera.width / 2.0, camera.height / 2.0])
        world = camera.pixel_to_plane(pixel[None, :], plane_z=SURFACE_HEIGHT)[0]
        grasps.append(GraspTarget(action=action, cell=cell, pixel=pixel, world=world))
    return tuple(grasps)


def example_transitions(states: tuple[State, ...], space: DiscreteSpace, rng: np.random.Generator,
                        count: int = 20) -> list[Transition]:
    """``count`` transitions cycling through ``states`` with random actions and rewards."""
    out = []
    for t in range(count):
        s, s2 = states[t % len(states)], states[(t + 1) % len(states)]
        out.append(Transition(state=s, action=int(rng.integers(space.n)), reward=float(rng.uniform(0, 10)),
                              next_state=s2, terminated=t % 7 == 6, next_action=int(rng.integers(space.n))))
    return out


def default_examples(rng: np.random.Generator, *, rows: int = DEFAULT_GRID[0], cols: int = DEFAULT_GRID[1],
                     action_space: DiscreteSpace | None = None) -> ContractExamples:
    """The generic examples the kit uses unless a component provides its own.

    Args:
        rng: Seeds every draw.
        rows: Grid rows of the action space when ``action_space`` is not given.
        cols: Grid columns of the action space when ``action_space`` is not given.
        action_space: The component's action space; the states and grasps are laid out for it.

    Returns:
        A curve observation, a blank one, the curve's percept, a target shape, three generic
        states of ``action_space`` and a grasp in each.
    """
    space = action_space if action_space is not None else DiscreteSpace.grid(rows, cols)
    observation, path_px = example_curve_observation(rng)
    states = example_states(rng, space)
    return ContractExamples(observation=observation, blank_observation=example_blank_observation(),
                            percept=example_percept(observation, path_px), goal=example_goal(rng), states=states,
                            action_space=space, grasps=example_grasps(states, space, observation.image().camera, rng))
