"""A pipeline's simulator as a transition model: run a step, read its outcome, restore the scene."""

from __future__ import annotations

import copy
from collections.abc import Iterator
from contextlib import contextmanager

from .episode import DecisionStep
from .interfaces.model import Prediction, TransitionModel
from .types import State


class SimulatedTransitionModel(TransitionModel):
    """Predicts an action's outcome by executing it in the live scene and rolling the scene back.

    The step is the pipeline's own (:meth:`DecisionStep.act`: the task's primitives, observe,
    perceive, reward), so the prediction is exactly what acting would give. The scene is restored
    from a snapshot (:meth:`Scene.save_state`), the perception RNG and the perception's memory
    (:meth:`~manipipe.core.interfaces.perception.Perception.memory_state`) from their saved states,
    so predicting changes no later number of the run.

    Args:
        stepper: the decision step whose scene (one that ``supports_snapshots``) is simulated; the
            goal is that of the episode in progress.
    """

    def __init__(self, stepper: DecisionStep) -> None:
        self.stepper = stepper
        self.predictions = 0
        """How many steps were simulated (for reports and benchmarks)."""

    @property
    def available(self) -> bool:
        """Whether the scene can save and restore its state."""
        return self.stepper.scene.supports_snapshots

    def predict(self, state: State, action: int) -> Prediction:
        """Execute ``action`` from the scene's current state (which must be ``state``'s) and undo it."""
        with self.branch(state, action) as prediction:
            return prediction

    @contextmanager
    def branch(self, state: State, action: int) -> Iterator[Prediction]:
        """Execute ``action``; inside the block the scene holds the outcome; on leaving it, it is undone."""
        stepper = self.stepper
        scene = stepper.scene
        snapshot = scene.save_state()
        rng_state = stepper.perception_rng.bit_generator.state
        memory = copy.deepcopy(stepper.perception.memory_state())
        try:
            _, _, next_state, record = stepper.act(state, int(action))
            self.predictions += 1
            failed = record.fault is not None or record.perception_failed
            message = record.fault or ("perception failed" if record.perception_failed else "")
            yield Prediction(next_state=next_state, reward=record.reward, metrics=dict(record.metrics),
                             terminated=record.terminated, failed=failed, message=message)
        finally:
            scene.restore_state(snapshot)
            scene.discard_state(snapshot)
            stepper.perception_rng.bit_generator.state = rng_state
            stepper.perception.load_memory_state(memory)
