"""The ``dqn`` learner plugin: a TorchRL deep Q-network grasp policy with prioritized replay.

Light registration module: it imports only the pydantic config (no torch); the policy class is
resolved from a ``"module:attribute"`` string when it is built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

from .config import DQNConfig

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["CONTRACT_PARAMS", "DQNConfig", "manipipe_register"]

CONTRACT_PARAMS: dict[str, object] = {"channels": 8, "batch_size": 8, "learn_starts": 4, "buffer_size": 64}
"""A small network and batch for the contract-test kit (20 transitions train it)."""


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Register the ``dqn`` policy."""
    registry.add(
        "policy",
        "dqn",
        factory="manipipe.plugins.learners.dqn.policy:DQNPolicy",
        config=DQNConfig,
        requires=("torch", "torchrl", "tensordict"),
        extra="torch",
        description="TorchRL DQN (QValueActor over a 5-conv CNN, DQNLoss, double DQN, target network) with "
        "rank-based or proportional prioritized replay",
        contract_params=CONTRACT_PARAMS,
    )
