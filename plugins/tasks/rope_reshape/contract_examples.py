"""The rope application's inputs for the contract-test kit: a rope image, its target and rope states.

The kit's generic examples are application-free; the rope components (``grid_path``,
``projection``, ``rope_reshape`` and the baselines) need states of their own kind, so their classes
define ``contract_examples(rng)`` delegating to :func:`rope_contract_examples`, and the task
``contract_goal_context()`` delegating to :func:`rope_goal_context`. The rope is the kit's curve
image at the rope's length; the states are what ``grid_path`` makes of it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from manipipe.core.spaces import DiscreteSpace
from manipipe.core.testing.examples import (
    ContractExamples,
    example_blank_observation,
    example_curve_observation,
    example_goal,
    example_goal_context,
    example_percept,
)
from manipipe.core.types import FloatArray, GoalContext, GraspTarget, Observation, ShapeGoal

from .dlo.grid import cell_of_pixel
from .representation import GridPathRepresentation
from .state import RopeState

__all__ = [
    "ROPE_LENGTH",
    "example_rope_goal",
    "example_rope_grasp",
    "example_rope_observation",
    "example_rope_state",
    "rope_contract_examples",
    "rope_goal_context",
]

ROPE_LENGTH = 0.5
"""Length (m) of the example rope."""


def example_rope_observation(
    rng: np.random.Generator, *, width: int = 32, height: int = 20
) -> tuple[Observation, FloatArray]:
    """A dark rope of :data:`ROPE_LENGTH` on a light, slightly noisy table; the observation and its pixel path."""
    return example_curve_observation(rng, width=width, height=height, length=ROPE_LENGTH)


def example_rope_goal(rng: np.random.Generator) -> ShapeGoal:
    """A target for the example rope: a rope of its length bent the other way and shifted."""
    return example_goal(rng, length=ROPE_LENGTH)


def example_rope_state(
    rng: np.random.Generator, *, rows: int = 10, cols: int = 16, width: int = 32, height: int = 20
) -> RopeState:
    """A rope state of a fresh example rope and target, made by the ``grid_path`` representation."""
    observation, path_px = example_rope_observation(rng, width=width, height=height)
    representation = GridPathRepresentation({"rows": rows, "cols": cols})
    state = representation.represent(example_percept(observation, path_px), goal=example_rope_goal(rng),
                                     observation=observation)
    assert isinstance(state, RopeState)
    return state


def example_rope_grasp(state: RopeState) -> GraspTarget:
    """The ``grid_path`` grasp of the cell holding the key point a third along the rope's current path."""
    assert state.current_path is not None and state.camera is not None
    rows, cols = state.values.shape
    u, v = state.current_path[len(state.current_path) // 3]
    i, j = cell_of_pixel(float(u), float(v), height=state.camera.height, width=state.camera.width, rows=rows,
                         cols=cols)
    return GridPathRepresentation({"rows": rows, "cols": cols}).grasp_target(state, i * cols + j)


def rope_contract_examples(rng: np.random.Generator, *, rows: int = 10, cols: int = 16) -> ContractExamples:
    """The examples of the rope components: a rope image, its percept, a target, rope states and a grasp in each.

    Args:
        rng: Seeds every draw.
        rows: Grid rows of the states (the default ``grid_path`` config has 10).
        cols: Grid columns of the states (the default ``grid_path`` config has 16).

    Returns:
        Examples whose states are three :class:`~.state.RopeState` of a ``rows x cols`` grid.
    """
    observation, path_px = example_rope_observation(rng)
    states = tuple(example_rope_state(rng, rows=rows, cols=cols) for _ in range(3))
    return ContractExamples(observation=observation, blank_observation=example_blank_observation(),
                            percept=example_percept(observation, path_px), goal=example_rope_goal(rng),
                            states=states, action_space=DiscreteSpace.grid(rows, cols),
                            grasps=tuple(example_rope_grasp(state) for state in states))


def rope_goal_context() -> GoalContext:
    """The kit's scene context (a 320x200 camera over the table) with the example rope's length."""
    return dataclasses.replace(example_goal_context(), cable_length=ROPE_LENGTH)
