"""Recorded demonstrations: the demonstration phase run once, replayed into any learner.

The demonstration phase of the training protocol does not depend on the learner (the
demonstrator acts; the learner only records and learns), and it is the slow part when the
demonstrator plans with the simulator. A :class:`DemonstrationLog` holds what the phase gave the
learner, episode by episode: every acted transition and every planned alternative (as the learner
sees their states: ``values``, ``valid_actions``, ``features``), the metrics and step rows, the
episode summaries, and the acting and perception RNG states and the demonstrator's state at its
end. :class:`~manipipe.core.protocols.Trainer` records one when it runs the phase from the start
and replays one instead of running it: the learner then receives the same calls in the same
order, so training continues exactly as if the demonstrator had acted (tested).

A log is keyed by everything the phase depends on (:func:`demonstration_key`: the spec without
its policy, evaluation and learner-side training fields) and stored with
:func:`~manipipe.core.checkpoints.write_checkpoint` (tensors and plain values, loaded with
``weights_only=True``).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .types import State, Transition

__all__ = ["DEMONSTRATION_FORMAT", "DemonstrationLog", "Ending", "demonstration_key", "demonstration_path",
           "learner_view"]

DEMONSTRATION_FORMAT = "manipipe.demonstrations"
DEMONSTRATION_VERSION = 1

# Training fields the demonstration phase does not depend on (the learner's side of it).
_LEARNER_SIDE = ("autonomous", "updates_per_transition", "learn_from_plans", "checkpoint_every", "evaluate_at",
                 "terminal_at_threshold")


def demonstration_key(spec: dict[str, Any]) -> str:
    """A 16-hex-digit key of everything a spec's demonstration phase depends on.

    Args:
        spec: the resolved spec as JSON (``PipelineSpec.model_dump(mode="json")``).
    """
    train = {k: v for k, v in (spec.get("train") or {}).items() if k not in _LEARNER_SIDE}
    relevant = {key: spec.get(key) for key in ("seed", "simulator", "perception", "representation", "release",
                                               "primitives", "planner", "task")}
    relevant["train"] = train
    relevant["format"] = DEMONSTRATION_VERSION
    text = json.dumps(relevant, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def demonstration_path(directory: Path, spec: dict[str, Any]) -> Path:
    """Where the log of ``spec``'s demonstrations lives in ``directory``."""
    return directory / f"demonstrations-{spec.get('name', 'run')}-{demonstration_key(spec)}.ckpt"


def learner_view(state: State) -> State:
    """``state`` reduced to what a learner may use (``values``, ``valid_actions``, ``features``)."""
    return State(values=np.array(state.values), valid_actions=None if state.valid_actions is None
                 else np.array(state.valid_actions), features={k: np.array(v) for k, v in state.features.items()})


def _state_json(state: State) -> dict[str, Any]:
    return {"values": np.asarray(state.values), "valid": None if state.valid_actions is None
            else np.asarray(state.valid_actions), "features": {k: np.asarray(v) for k, v in state.features.items()}}


def _state_from(data: dict[str, Any]) -> State:
    return State(values=np.asarray(data["values"]), valid_actions=None if data["valid"] is None
                 else np.asarray(data["valid"], dtype=bool),
                 features={k: np.asarray(v, dtype=float) for k, v in data["features"].items()})


@dataclass(frozen=True)
class Ending:
    """How a recorded transition ended its episode, so that replay can apply ``train.terminal_at_threshold``."""

    task_terminal: bool
    """The task ended the episode (terminal whatever the protocol says)."""
    at_threshold: bool
    """The next state reached the curriculum threshold."""
    last: bool
    """The episode ended with this transition (cut when it is not terminal)."""

    def flags(self, *, terminal_at_threshold: bool) -> tuple[bool, bool]:
        """``(terminated, truncated)`` under the protocol's ``terminal_at_threshold``."""
        terminated = self.task_terminal or (self.at_threshold and terminal_at_threshold)
        return terminated, self.last and not terminated


def transition_json(transition: Transition, ending: Ending) -> dict[str, Any]:
    """A transition as plain values and arrays (its states as the learner sees them) and its ending."""
    return {"state": _state_json(transition.state), "action": int(transition.action),
            "reward": float(transition.reward), "next_state": _state_json(transition.next_state),
            "ending": [ending.task_terminal, ending.at_threshold, ending.last],
            "next_action": None if transition.next_action is None else int(transition.next_action),
            "info": dict(transition.info)}


def transition_from(data: dict[str, Any], *, terminal_at_threshold: bool) -> Transition:
    """Undo :func:`transition_json` under the protocol's ``terminal_at_threshold``."""
    terminated, truncated = Ending(*(bool(x) for x in data["ending"])).flags(
        terminal_at_threshold=terminal_at_threshold)
    return Transition(state=_state_from(data["state"]), action=int(data["action"]), reward=float(data["reward"]),
                      next_state=_state_from(data["next_state"]), terminated=terminated, truncated=truncated,
                      next_action=None if data["next_action"] is None else int(data["next_action"]),
                      info=dict(data["info"]))


@dataclass
class DemonstrationLog:
    """The demonstration phase as the learner received it (see the module docstring).

    ``episodes`` holds one entry per episode: ``steps``, a list of ``{"planned": [transition...],
    "acted": transition or None (a simulator fault), "metrics": row, "row": step row}``, and
    ``summary``, the episode's JSON summary. ``end`` holds the trainer's counters and RNG states
    after the phase.
    """

    key: str
    episodes: list[dict[str, Any]] = field(default_factory=list)
    end: dict[str, Any] = field(default_factory=dict)

    @property
    def transitions(self) -> int:
        """Acted transitions in the log."""
        return sum(len(e["steps"]) for e in self.episodes)

    def start_episode(self) -> None:
        """Open the next episode's entry."""
        self.episodes.append({"steps": [], "summary": None})

    def add_step(self, *, planned: list[tuple[Transition, Ending]], acted: tuple[Transition, Ending] | None,
                 metrics: dict[str, Any]) -> None:
        """Record one demonstrated step of the open episode (metrics without the learner's)."""
        self.episodes[-1]["steps"].append({"planned": [transition_json(*t) for t in planned],
                                           "acted": None if acted is None else transition_json(*acted),
                                           "metrics": dict(metrics), "row": None})

    def set_row(self, row: dict[str, Any]) -> None:
        """The metrics-log row of the open episode's last step (without the learner's metrics)."""
        self.episodes[-1]["steps"][-1]["row"] = {k: v for k, v in row.items() if not k.startswith("learn_")}

    def end_episode(self, summary: dict[str, Any]) -> None:
        """Close the open episode with its summary."""
        self.episodes[-1]["summary"] = dict(summary)

    def save(self, path: Path) -> Path:
        """Write the log atomically (tensors and plain values)."""
        from .checkpoints import to_safe, write_checkpoint

        path.parent.mkdir(parents=True, exist_ok=True)
        return write_checkpoint(path, {"log_format": DEMONSTRATION_FORMAT,
                                       "log_version": DEMONSTRATION_VERSION, "key": self.key,
                                       "episodes": to_safe(self.episodes), "end": to_safe(self.end)})

    @classmethod
    def load(cls, path: Path, *, key: str) -> DemonstrationLog:
        """Read a log written by :meth:`save`.

        Raises:
            InputError: the file is not a demonstrations recording, or one of another spec's demonstrations.
        """
        from .checkpoints import from_safe, read_checkpoint

        payload = read_checkpoint(path, what="demonstrations recording",
                                  remedy="delete it to record the demonstrations again")
        if payload.get("log_format") != DEMONSTRATION_FORMAT:
            raise InputError(f"{path}: not a demonstrations recording (a manipipe file of another kind); delete it "
                             "to record the demonstrations again")
        if payload.get("log_version") != DEMONSTRATION_VERSION:
            raise InputError(f"{path}: demonstrations recording version {payload.get('log_version')!r}, this "
                             f"manipipe reads version {DEMONSTRATION_VERSION}; delete it to record it again")
        if payload.get("key") != key:
            raise InputError(f"{path}: the demonstrations of another spec (key {payload.get('key')!r}, this spec's is "
                             f"{key!r})")
        return cls(key=key, episodes=from_safe(payload["episodes"]), end=from_safe(payload["end"]))
