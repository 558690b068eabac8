"""The ``pybullet`` simulator plugin: scene descriptions compiled in PyBullet (capsule-chain cable, magic gripper).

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

CONTRACT_PARAMS: dict[str, object] = {}
"""Engine params for the contract-test kit (its scene is the kit's own small scene description)."""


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
        description="PyBullet: capsule-chain cable on a surface, rigid objects, overhead camera (TinyRenderer, "
                    "GT mask), magic floating gripper or arm",
        contract_params=CONTRACT_PARAMS,
    )
