"""The ``mujoco`` simulator plugin: scene descriptions compiled in MuJoCo 4 (1D flexcomp cable, mocap gripper).

This module is the light registration module: it imports no MuJoCo; the simulator class is
resolved from a ``"module:attribute"`` string only when it is built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

from .config import MujocoConfig

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["CONTRACT_PARAMS", "MujocoConfig", "manipipe_register"]

CONTRACT_PARAMS: dict[str, object] = {}
"""Engine params for the contract-test kit (its scene is the kit's own small scene description)."""


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Register the ``mujoco`` simulator."""
    registry.add(
        "simulator",
        "mujoco",
        factory="manipipe.plugins.simulators.mujoco.simulator:MujocoSimulator",
        config=MujocoConfig,
        requires=("mujoco",),
        extra="mujoco",
        description="MuJoCo 4: flexcomp cable on a surface, rigid objects, overhead camera (EGL/OSMesa, GT "
                    "mask), mocap gripper or arm",
        contract_params=CONTRACT_PARAMS,
    )
