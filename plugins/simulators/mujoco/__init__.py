"""The ``mujoco`` simulator plugin: the rope-on-table scene in MuJoCo 4 (1D flexcomp rope, mocap gripper).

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
    """Register the ``mujoco`` simulator."""
    registry.add(
        "simulator",
        "mujoco",
        factory="manipipe.plugins.simulators.mujoco.simulator:MujocoSimulator",
        config=MujocoConfig,
        requires=("mujoco",),
        extra="mujoco",
        description="MuJoCo 4: flexcomp rope on a table, overhead camera (EGL/OSMesa, GT mask), mocap gripper",
        contract_params=CONTRACT_PARAMS,
    )
