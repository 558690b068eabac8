"""The ``pybullet`` simulator plugin: the rope-on-table scene in PyBullet (capsule-chain rope, magic gripper).

This module is the light registration module: it imports no PyBullet; the simulator class is
resolved from a ``"module:attribute"`` string only when it is built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

from .config import PybulletConfig

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["CONTRACT_PARAMS", "PybulletConfig", "manipipe_register"]

CONTRACT_PARAMS: dict[str, object] = {
    "scene": {
        "rope": {"segments": 10},
        "camera": {"width": 64, "height": 40},
        "appearance": {"texture_size": 32},
        "settle": {"max_time": 1.0},
    },
}
"""A small scene for the contract-test kit: a 10-segment rope under a 64x40 camera, short settles."""


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Register the ``pybullet`` simulator."""
    registry.add(
        "simulator",
        "pybullet",
        factory="manipipe.plugins.simulators.pybullet.simulator:PybulletSimulator",
        config=PybulletConfig,
        requires=("pybullet",),
        extra="pybullet",
        description="PyBullet: capsule-chain rope on a table, overhead camera (TinyRenderer, GT mask), "
                    "magic floating gripper",
        contract_params=CONTRACT_PARAMS,
    )
