"""Shared machinery of the tabular learners: Q-table, epsilon-greedy acting, step counter, checkpoints.

Subclasses define only :meth:`TabularPolicy._td_target`, the update rule's target.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, cast

import numpy as np

from manipipe.core.config import ComponentConfig
from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces.policy import GraspPolicy
from manipipe.core.spaces import DiscreteSpace
from manipipe.core.types import State, Transition

from .config import TabularConfig
from .table import BoolArray, FloatArray, QTable, read_checkpoint, state_key, write_checkpoint

__all__ = ["TabularPolicy"]


class TabularPolicy(GraspPolicy):
    """A learner holding one Q-value per (state, action), states keyed by :func:`state_key` of ``values``.

    Acting is epsilon-greedy with epsilon from ``config.epsilon`` at the current step; the step
    counts :meth:`learn` calls (each advances the schedule by one). ``explore=False`` acts greedily.
    Greedy ties are broken uniformly with the ``rng`` passed to :meth:`act`.
    """

    Config: ClassVar[type[ComponentConfig]] = TabularConfig
    learns: ClassVar[bool] = True
    algorithm: ClassVar[str] = "tabular"
    """Name written to and checked in checkpoint headers."""

    def __init__(
        self, config: ComponentConfig | Mapping[str, Any] | None = None, *, action_space: DiscreteSpace
    ) -> None:
        super().__init__(config, action_space=action_space)
        self.settings: TabularConfig = cast(TabularConfig, self.config)
        self.table = QTable(action_space.n, initial=self.settings.initial_q)
        self._step = 0

    @property
    def step(self) -> int:
        """Number of learning updates so far (drives the epsilon schedule)."""
        return self._step

    @property
    def epsilon(self) -> float:
        """The exploration rate in force now: ``config.epsilon.value(step)``."""
        return self.settings.epsilon.value(self._step)

    def action_values(self, state: State) -> FloatArray:
        """The Q-values of ``state`` laid out like the action space (a grid when it has a shape)."""
        values = self.q_values(state)
        return values.reshape(self.action_space.shape) if self.action_space.shape else values

    def key(self, state: State) -> bytes:
        """The Q-table key of ``state`` (from ``state.values`` only)."""
        return state_key(state.values)

    def q_values(self, state: State) -> FloatArray:
        """A copy of the Q-values of ``state`` (``initial_q`` everywhere when it was never updated)."""
        return self.table.values(self.key(state))

    def _mask(self, state: State) -> BoolArray | None:
        """The valid-action mask to explore among, when configured and the state has one."""
        if not self.settings.explore_valid_only or state.valid_actions is None:
            return None
        mask = np.asarray(state.valid_actions)
        if mask.size != self.action_space.n:
            raise InvalidInputError(
                f"{self.registry_name}: state.valid_actions has {mask.size} entries, "
                f"the action space has {self.action_space.n}"
            )
        return mask.reshape(-1).astype(bool)

    def _act(self, state: State, *, rng: np.random.Generator, explore: bool) -> int:
        epsilon = self.epsilon if explore else 0.0
        return self.table.epsilon_greedy(self.key(state), epsilon, rng, among=self._mask(state))

    def _learn(self, transition: Transition, *, updates: int = 1) -> dict[str, float]:
        """One TD update ``Q(s,a) += alpha * (target - Q(s,a))``, then one schedule step.

        ``updates`` is ignored: the tabular rules make one update per transition (there is no replay).

        Returns:
            ``td_error`` (target minus the old Q(s,a)) and ``epsilon`` (the rate in force after the step).
        """
        reward = float(transition.reward)
        if not math.isfinite(reward):
            raise InvalidInputError(f"{self.registry_name}: transition reward must be finite, got {reward!r}")
        target = self._td_target(transition, reward)
        row = self.table.row(self.key(transition.state))
        td_error = target - float(row[transition.action])
        row[transition.action] += self.settings.alpha * td_error
        self._step += 1
        return {"td_error": float(td_error), "epsilon": self.epsilon}

    @abc.abstractmethod
    def _td_target(self, transition: Transition, reward: float) -> float:
        """The TD target of ``transition`` (``reward`` is its validated, finite reward)."""

    def _bootstrap(self, transition: Transition) -> bool:
        """Whether the target bootstraps from the next state: every transition but a terminal one."""
        return not transition.terminated

    def state_dict(self) -> dict[str, Any]:
        """The learned state as numpy arrays and ints.

        Returns:
            ``keys`` (uint8 buffer), ``offsets`` (int64, K + 1), ``values`` (K x n float64),
            ``step`` and ``n_actions``.
        """
        keys, offsets, values = self.table.to_arrays()
        return {"keys": keys, "offsets": offsets, "values": values, "step": self._step,
                "n_actions": self.action_space.n}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict` output (copied).

        Raises:
            InvalidInputError: For a malformed state dict or one made for another action count.
        """
        missing = [k for k in ("keys", "offsets", "values", "step") if k not in state]
        if missing:
            raise InvalidInputError(f"{self.registry_name}: state dict lacks {missing}")
        n = state.get("n_actions", self.action_space.n)
        if n != self.action_space.n:
            raise InvalidInputError(
                f"{self.registry_name}: state dict is for {n!r} actions, "
                f"the action space has {self.action_space.n}"
            )
        step = state["step"]
        if isinstance(step, bool) or not isinstance(step, int | np.integer) or int(step) < 0:
            raise InvalidInputError(
                f"{self.registry_name}: state dict step must be an integer >= 0, got {step!r}"
            )
        table = QTable.from_arrays(
            state["keys"], state["offsets"], state["values"],
            n_actions=self.action_space.n, initial=self.settings.initial_q,
        )
        self.table = table
        self._step = int(step)

    def _save(self, path: Path) -> None:
        write_checkpoint(path, algorithm=self.algorithm, state=self.state_dict())

    def _load(self, path: Path) -> None:
        self.load_state_dict(read_checkpoint(path, algorithm=self.algorithm, n_actions=self.action_space.n))
