"""Registration of core's generic components: the ``pick``, ``drop``, ``place`` and ``move`` primitives.

Light on purpose: the classes are named as strings and imported only when built.
"""

from __future__ import annotations

from manipipe.registry.components import ComponentRegistry
from manipipe.registry.hookspecs import hookimpl

from .config import PrimitiveConfig


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Add core's motion primitives."""
    registry.add(
        "primitive", "pick",
        factory="manipipe.core.components.primitives:PickPrimitive", config=PrimitiveConfig,
        description="Approach at z* + z', descend, close the gripper, lift (void grasp when nothing is caught)",
    )
    registry.add(
        "primitive", "drop",
        factory="manipipe.core.components.primitives:DropPrimitive", config=PrimitiveConfig,
        description="Carry to above the release point, lower, open the gripper, retreat",
    )
    registry.add(
        "primitive", "place",
        factory="manipipe.core.components.primitives:PlacePrimitive", config=PrimitiveConfig,
        description="Put down what is held at the target: carry above it, lower, open, retreat (fails holding nothing)",
    )
    registry.add(
        "primitive", "move",
        factory="manipipe.core.components.primitives:MovePrimitive", config=PrimitiveConfig,
        description="Take the tool frame to the target pose (through the planner for an arm)",
    )
