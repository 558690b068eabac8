"""The ``phase_tuple`` representation: percept + controller report -> the paper's state tuple, discretised.

State ``values`` (:data:`~.state.FIELDS`): ``(phase, coordinate, shape, speed, alignment)``. The
phase and the coordinate come from the robot controller's report (``observation.controller``), the
classes from the ``proximity`` percept. Actions: in the pre-pick phase action ``k`` is pre-pick
coordinate ``k``; in the pick phase action ``k`` is pick coordinate ``k // grasp_poses`` with grasp
pose ``k % grasp_poses`` (the task's layout); the action space is as large as the larger of the two
and ``valid_actions`` marks those of the phase (none when nothing was perceived).
"""

from __future__ import annotations

from typing import ClassVar, cast

import numpy as np

from manipipe.core.config import ComponentConfig
from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces.representation import ShapeRepresentation
from manipipe.core.spaces import DiscreteSpace, IntegerBoxSpace
from manipipe.core.types import Goal, GraspTarget, Observation, Percept, State

from .config import PhaseTupleConfig
from .examples_mixin import ConveyorContractExamples
from .goals import ConveyorGoal
from .state import FIELDS, PHASES, UNKNOWN, ConveyorState

__all__ = ["PhaseTupleRepresentation"]


class PhaseTupleRepresentation(ConveyorContractExamples, ShapeRepresentation):
    """The discrete conveyor state (see the module docstring)."""

    Config: ClassVar[type[ComponentConfig]] = PhaseTupleConfig

    @property
    def settings(self) -> PhaseTupleConfig:
        """The typed config."""
        return cast(PhaseTupleConfig, self.config)

    @property
    def action_space(self) -> DiscreteSpace:
        """``max(pre_pick, pick)`` actions."""
        return DiscreteSpace(max(self.settings.pre_pick, self.settings.pick))

    @property
    def state_space(self) -> IntegerBoxSpace:
        """Five small integers (:data:`~.state.FIELDS`)."""
        return IntegerBoxSpace((len(FIELDS),), 0, max(len(PHASES), self.settings.pre_pick + 1, UNKNOWN + 1))

    def _represent(self, percept: Percept, *, goal: Goal, observation: Observation) -> State:
        controller = dict(observation.controller)
        phase = str(controller.get("phase", "pre_pick"))
        if phase not in PHASES:
            raise InvalidInputError(f"{self.registry_name}: the controller reports phase {phase!r}, not one of "
                                    f"{', '.join(PHASES)}")
        coordinate = controller.get("coordinate")
        features = percept.features if percept.found else {}
        classes = [int(features.get(f"{name}_index", UNKNOWN)) for name in ("shape", "speed", "alignment")]
        values = np.array([PHASES.index(phase), 0 if coordinate is None else int(coordinate) + 1, *classes],
                          dtype=np.int64)
        n = self.action_space.n
        valid = np.zeros(n, dtype=bool)
        # Nothing perceived: no action is known to be worth anything (every grasp is void).
        if percept.found and phase == "pre_pick":
            valid[: self.settings.pre_pick] = True
        elif percept.found and phase == "pick":
            valid[: self.settings.pick] = True
        elif percept.found:
            valid[:] = True  # an ended episode: nothing to choose, every action is the same no-op
        return ConveyorState(values=values, valid_actions=valid, phase=phase, time=float(observation.time),
                             estimates=dict(features),
                             controller=controller, goal=goal if isinstance(goal, ConveyorGoal) else None,
                             ground_truth=observation.ground_truth)

    def _grasp_target(self, state: State, action: int) -> GraspTarget:
        if not isinstance(state, ConveyorState):
            raise InvalidInputError(f"{self.registry_name}: grasp_target() needs a ConveyorState (from its own "
                                    f"represent()), got {type(state).__name__}")
        void = state.valid_actions is not None and not bool(state.valid_actions[action])
        return GraspTarget(action=action, cell=(PHASES.index(state.phase), action), void=void)
