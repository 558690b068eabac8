"""The ``reach_cell`` task: a floating gripper above a table moves, cell by cell, to a target cell of a grid."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces import MotionPrimitive, Planner, Scene, Task
from manipipe.core.scenes.description import CameraConfig, SceneDescription
from manipipe.core.types import (
    Execution,
    Goal,
    GoalContext,
    GraspTarget,
    Pose,
    PrimitiveResult,
    ReleaseTarget,
    State,
)

from .cells import CellGrid, CellPairState, TargetCell
from .config import ReachCellConfig

if TYPE_CHECKING:
    from manipipe.core.testing import ContractExamples

__all__ = ["ReachCellTask"]

NOT_PERCEIVED_DISTANCE = -1.0
"""The ``distance_cells`` metric of a step after which the gripper was not perceived."""


class ReachCellTask(Task):
    """Bring the floating gripper over a target cell of a ``rows x cols`` grid over the camera's view.

    The scene is a table, the overhead camera and the floating gripper (no cable, nothing to grasp).
    A goal is a :class:`~manipipe_reach_cell.cells.TargetCell`; a goal set is ``targets`` cells drawn
    with the goal generator. A decision is one ``move`` of the gripper to the grasp target (a cell
    centre above the table); a void grasp (a move off the grid) moves nothing. The reward is
    ``success_reward`` for the step that ends over the target cell and ``step_reward`` for any other;
    ``progress`` is one minus the moves still needed over the grid's largest distance. Episodes are
    truncated after ``max_steps`` steps.
    """

    Config: ClassVar[type[ReachCellConfig]] = ReachCellConfig
    config: ReachCellConfig
    required_primitives: ClassVar[tuple[str, ...]] = ("move",)
    progress_metric: ClassVar[str] = "closeness"
    progress_label: ClassVar[str] = "1 - moves needed / largest cell distance"
    success_description: ClassVar[str] = "the gripper is over the target cell"

    def scene_description(self, *, seed: int) -> SceneDescription:
        """A plain table under a small overhead camera, with the floating gripper and no cable (nothing is random)."""
        del seed
        camera = CameraConfig(width=self.config.camera_width, height=self.config.camera_height)
        return SceneDescription(name="reach_cell", cable=None, camera=camera, robot="floating_gripper")

    def _goals(self, *, context: GoalContext, rng: np.random.Generator) -> list[Goal]:
        if context.workspace is None:
            raise InvalidInputError(f"{self.registry_name}: the goal context has no workspace (the surface area in "
                                    "view), so there is no grid to choose target cells on")
        cfg = self.config
        grid = CellGrid.over(context.workspace, rows=cfg.rows, cols=cfg.cols, surface_height=context.table_height)
        rounds = -(-cfg.targets // grid.size)
        indices = np.concatenate([rng.permutation(grid.size) for _ in range(rounds)])[: cfg.targets]
        goals: list[Goal] = []
        for index in indices:
            cell = grid.cell(int(index))
            goals.append(TargetCell(name=f"cell-{cell[0]}-{cell[1]}", cell=cell, grid=grid))
        return goals

    def _execute(self, *, state: State, grasp: GraspTarget, release: ReleaseTarget, scene: Scene,
                 primitives: Mapping[str, MotionPrimitive], planner: Planner | None) -> Execution:
        del state, release
        if grasp.void or grasp.world is None:
            return Execution()
        x, y, z = (float(v) for v in grasp.world)
        result = primitives["move"].execute(robot=scene.robot, target=Pose.from_xyz_yaw(x, y, z), planner=planner)
        fault = (result.message or "simulator fault") if result.failure == "simulator_fault" else None
        return Execution(results={"move": result}, sim_time=result.sim_time, fault=fault)

    def _reward(self, *, state: State, action: int, next_state: State,
                results: Mapping[str, PrimitiveResult]) -> float:
        del state, action, results
        return self.config.success_reward if self.is_success(next_state) else self.config.step_reward

    def metrics(self, *, state: State, next_state: State,
                results: Mapping[str, PrimitiveResult] | None = None) -> dict[str, float]:
        """``distance_cells``: the moves still needed after the step (-1 when the gripper was not perceived)."""
        del state, results
        moves = _cell_state(next_state, owner=self.registry_name).moves_needed
        return {"distance_cells": NOT_PERCEIVED_DISTANCE if moves is None else float(moves)}

    def is_success(self, state: State) -> bool:
        """Whether the gripper is over the target cell."""
        return _cell_state(state, owner=self.registry_name).reached

    def progress(self, state: State) -> float:
        """One minus the moves still needed over the grid's largest distance (0 when not perceived)."""
        cell_state = _cell_state(state, owner=self.registry_name)
        moves = cell_state.moves_needed
        if moves is None:
            return 0.0
        largest = max(1, cell_state.grid.largest_distance)
        return float(np.clip(1.0 - moves / largest, 0.0, 1.0))

    def is_truncated(self, *, step: int) -> bool:
        """Whether ``max_steps`` steps are done."""
        return step >= self.config.max_steps

    @classmethod
    def contract_examples(cls, rng: np.random.Generator) -> ContractExamples:
        """States of the task: the gripper off the grid, on it away from the target, and over the target."""
        from .contract_examples import reach_cell_examples

        return reach_cell_examples(rng)


def _cell_state(state: State, *, owner: str) -> CellPairState:
    if not isinstance(state, CellPairState):
        raise InvalidInputError(f"{owner}: needs the states of the cell_pair representation (CellPairState), got "
                                f"{type(state).__name__}")
    return state
