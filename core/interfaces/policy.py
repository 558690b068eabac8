"""Grasp policies: a state in, the action (grasp cell or discrete choice) out; learners learn."""

from __future__ import annotations

import abc
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ..config import ComponentConfig
from ..errors import InvalidInputError
from ..spaces import DiscreteSpace
from ..types import State, Transition
from .component import Component
from .model import Prediction, TransitionModel


class GraspPolicy(Component):
    """Chooses where to grasp.

    A policy is built for one action space (the representation's). ``learns`` says whether
    :meth:`learn` changes it; heuristic policies do not learn. The learnable state round-trips
    through :meth:`state_dict` / :meth:`load_state_dict` and :meth:`save` / :meth:`load`. A planning
    policy (``uses_model``) may be lent a :class:`TransitionModel` of the live scene.
    """

    role: ClassVar[str] = "policy"
    learns: ClassVar[bool] = False
    needs_next_action: ClassVar[bool] = False
    """Whether :meth:`learn` needs ``next_action`` on every non-terminal transition (on-policy TD: SARSA),
    so a protocol also chooses it where an episode is cut (truncated) rather than ended."""
    uses_model: ClassVar[bool] = False
    """Whether the policy plans with a :class:`TransitionModel` when one is lent (:meth:`bind_model`)."""

    def __init__(
        self, config: ComponentConfig | Mapping[str, Any] | None = None, *, action_space: DiscreteSpace
    ) -> None:
        super().__init__(config)
        if not isinstance(action_space, DiscreteSpace):
            raise InvalidInputError(
                f"{type(self).__name__}: action_space must be a DiscreteSpace, got {type(action_space).__name__}"
            )
        self.action_space = action_space
        self.model: TransitionModel | None = None
        self.planned: list[tuple[State, int, Prediction]] = []
        """What the last :meth:`act` call predicted with the lent model: ``(state, action, prediction)``
        for every simulated step (empty for policies that do not plan)."""

    def bind_model(self, model: TransitionModel | None) -> None:
        """Lend (or, with None, take back) a transition model of the live scene for planning."""
        if model is not None and not isinstance(model, TransitionModel):
            raise InvalidInputError(
                f"{self.registry_name}: bind_model() takes a TransitionModel, got {type(model).__name__}")
        self.model = model

    def act(self, state: State, *, rng: np.random.Generator, explore: bool = True) -> int:
        """Choose an action in ``state`` (never mutating it); ``explore=False`` is the greedy policy."""
        if not isinstance(state, State):
            raise InvalidInputError(f"{self.registry_name}: act() takes a State, got {type(state).__name__}")
        self.planned = []
        action = self._act(state, rng=rng, explore=explore)
        return self.action_space.check(action, owner=self.registry_name)

    def learn(self, transition: Transition, *, updates: int = 1) -> dict[str, float]:
        """Learn from one transition; returns metrics (e.g. ``td_error``, ``epsilon``). No-op unless ``learns``.

        Args:
            transition: what happened in one decision step.
            updates: gradient updates a replay learner runs after storing it (the spec's
                ``train.updates_per_transition``); one-step learners such as tabular TD make their
                one update whatever it is.
        """
        if isinstance(updates, bool) or not isinstance(updates, int) or updates < 0:
            raise InvalidInputError(
                f"{self.registry_name}: learn(updates=...) must be an integer >= 0, got {updates!r}")
        if not isinstance(transition, Transition):
            raise InvalidInputError(
                f"{self.registry_name}: learn() takes a Transition, got {type(transition).__name__}"
            )
        self.action_space.check(transition.action, owner=f"{self.registry_name}.learn (transition.action)")
        if not self.learns:
            return {}
        return self._learn(transition, updates=updates)

    def reseed(self, seed: int) -> None:
        """Re-initialise whatever the policy draws at construction (network weights, replay sampler) from ``seed``.

        A pipeline calls it with a seed derived from its master seed; policies without such state ignore it.
        """

    def action_values(self, state: State) -> np.ndarray | None:
        """The policy's value of every action in ``state`` laid out like the action space, or None (heuristics)."""
        return None

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to restore this policy's learned state (empty for heuristics)."""
        return {}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned."""

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the learned state to ``path`` atomically (temporary file, then rename)."""
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(f".{target.name}.tmp")
        self._save(tmp)
        tmp.replace(target)
        return target

    def load(self, path: str | os.PathLike[str]) -> None:
        """Restore the learned state written by :meth:`save`; a missing or foreign file is an InvalidInputError."""
        source = Path(path)
        if not source.is_file():
            raise InvalidInputError(f"{source}: no such checkpoint file")
        self._load(source)

    def _save(self, path: Path) -> None:
        """Serialise the learned state to ``path`` (a JSON header by default)."""
        import json

        path.write_text(json.dumps({"policy": self.registry_name, "state": self.state_dict()}), encoding="utf-8")

    def _load(self, path: Path) -> None:
        """Read what :meth:`_save` wrote."""
        import json

        try:
            payload = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise InvalidInputError(f"{path}: not a {self.registry_name} checkpoint ({error})") from None
        if not isinstance(payload, dict) or "state" not in payload:
            raise InvalidInputError(f"{path}: not a {self.registry_name} checkpoint (no 'state' entry)")
        self.load_state_dict(payload["state"])

    @abc.abstractmethod
    def _act(self, state: State, *, rng: np.random.Generator, explore: bool) -> int:
        """Choose an action for a validated state."""

    def _learn(self, transition: Transition, *, updates: int = 1) -> dict[str, float]:
        """Learning step; policies that set ``learns = True`` override it (the contract kit checks)."""
        return {}
