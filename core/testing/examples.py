"""Small, self-labelling inputs for contract checks: a rope image, its percept, a state, a transition.

Everything is drawn with numpy from a seeded generator, at the kit's small sizes (a 32x20 image
by default), so a third party can run the kit with nothing but manipipe installed. A component
can supply inputs of its own domain by defining a classmethod ``contract_examples(rng)`` that
returns :class:`ContractExamples`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from manipipe.plugins.tasks.rope_reshape.dlo.raster import rasterize_path
from manipipe.plugins.tasks.rope_reshape.state import RopeState

from ..camera import CameraModel
from ..spaces import DiscreteSpace
from ..types import CameraImage, GroundTruth, Observation, Percept, ShapeGoal, State, Transition

TABLE_HEIGHT = 0.0
ROPE_LENGTH = 0.5


@dataclass(frozen=True)
class ContractExamples:
    """Inputs the checks feed a component; any may be None when it does not apply."""

    observation: Observation | None = None
    blank_observation: Observation | None = None
    percept: Percept | None = None
    goal: ShapeGoal | None = None
    states: tuple[State, ...] = ()
    action_space: DiscreteSpace | None = None


def example_camera(width: int = 32, height: int = 20) -> CameraModel:
    """An overhead camera 0.8 m above the table whose view spans about 0.8 m x 0.5 m."""
    return CameraModel.look_at(eye=(0.0, 0.0, TABLE_HEIGHT + 0.8), target=(0.0, 0.0, TABLE_HEIGHT),
                               width=width, height=height, fovy_deg=34.0)


def example_rope_world(rng: np.random.Generator, n: int = 24) -> np.ndarray:
    """A gently curved rope of :data:`ROPE_LENGTH` on the table, ``(n, 3)`` world points."""
    t = np.linspace(-0.5, 0.5, n)
    bend = rng.uniform(-0.08, 0.08)
    x = t * ROPE_LENGTH * 0.9
    y = bend * np.cos(np.pi * t) + rng.uniform(-0.02, 0.02)
    return np.column_stack([x, y, np.full(n, TABLE_HEIGHT)])


def example_rope_observation(
    rng: np.random.Generator, *, width: int = 32, height: int = 20
) -> tuple[Observation, np.ndarray]:
    """A dark rope on a light, slightly noisy table; returns the observation and its pixel path."""
    camera = example_camera(width, height)
    world = example_rope_world(rng)
    path_px = camera.project(world)
    thickness = max(3.0, 0.12 * height)
    mask = rasterize_path(path_px, width=width, height=height, thickness_px=thickness)
    rgb = np.full((height, width, 3), 225, dtype=np.uint8)
    rgb = np.clip(rgb.astype(int) + rng.integers(-8, 9, size=rgb.shape), 0, 255).astype(np.uint8)
    rgb[mask] = (30, 30, 35)
    truth = GroundTruth(rope_vertices=world, rope_mask=mask)
    observation = Observation(images={"top": CameraImage(rgb=rgb, camera=camera)}, ground_truth=truth,
                              table_height=TABLE_HEIGHT)
    return observation, path_px


def example_blank_observation(*, width: int = 32, height: int = 20) -> Observation:
    """A table with no rope on it."""
    camera = example_camera(width, height)
    rgb = np.full((height, width, 3), 225, dtype=np.uint8)
    return Observation(images={"top": CameraImage(rgb=rgb, camera=camera)}, table_height=TABLE_HEIGHT)


def example_goal(rng: np.random.Generator) -> ShapeGoal:
    """A target: the example rope shifted and bent the other way."""
    world = example_rope_world(rng)
    points = world[:, :2] * np.array([1.0, -1.0]) + np.array([0.0, 0.05])
    return ShapeGoal(name="contract_target", points=points, family="contract")


def example_rope_state(
    rng: np.random.Generator, *, rows: int = 10, cols: int = 16, width: int = 32, height: int = 20
) -> RopeState:
    """A rope state of the example rope and goal, made by core's ``grid_path`` representation."""
    from manipipe.plugins.tasks.rope_reshape.representation import GridPathRepresentation

    observation, path_px = example_rope_observation(rng, width=width, height=height)
    mask = observation.ground_truth.rope_mask if observation.ground_truth else None
    percept = Percept(found=True, mask=mask, path=path_px, image_size=(width, height))
    representation = GridPathRepresentation({"rows": rows, "cols": cols})
    state = representation.represent(percept, goal=example_goal(rng), observation=observation)
    assert isinstance(state, RopeState)
    return state


def example_transitions(states: tuple[State, ...], space: DiscreteSpace, rng: np.random.Generator,
                        count: int = 20) -> list[Transition]:
    """``count`` transitions between the example states with random actions and rewards."""
    out = []
    for t in range(count):
        s, s2 = states[t % len(states)], states[(t + 1) % len(states)]
        out.append(Transition(state=s, action=int(rng.integers(space.n)), reward=float(rng.uniform(0, 10)),
                              next_state=s2, terminated=t % 7 == 6, next_action=int(rng.integers(space.n))))
    return out


def default_examples(rng: np.random.Generator, *, rows: int = 10, cols: int = 16) -> ContractExamples:
    """The rope-domain examples the kit uses unless a component provides its own."""
    observation, path_px = example_rope_observation(rng)
    mask = observation.ground_truth.rope_mask if observation.ground_truth else None
    percept = Percept(found=True, mask=mask, path=path_px, image_size=(32, 20))
    states = tuple(example_rope_state(rng, rows=rows, cols=cols) for _ in range(3))
    return ContractExamples(observation=observation, blank_observation=example_blank_observation(),
                            percept=percept, goal=example_goal(rng), states=states,
                            action_space=DiscreteSpace.grid(rows, cols))
