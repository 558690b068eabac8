"""Registration of core's reference components: ``grid_path``, ``projection``, ``rope_reshape``, ``pick``, ``drop``.

Light on purpose: the classes are named as strings and imported only when built.
"""

from __future__ import annotations

from manipipe.registry.components import ComponentRegistry
from manipipe.registry.hookspecs import hookimpl

from .config import GridPathConfig, PrimitiveConfig, ProjectionReleaseConfig, RopeReshapeConfig


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Add core's reference components."""
    registry.add(
        "representation", "grid_path",
        factory="manipipe.core.components.grid_path:GridPathRepresentation", config=GridPathConfig,
        description="Spatial grid matrix + ordered key-point path; state s = 2 M_t + M* (Eq. 1)",
    )
    registry.add(
        "release", "projection",
        factory="manipipe.core.components.projection_release:PathProjectionRelease", config=ProjectionReleaseConfig,
        description="Release at the projection s = floor(k m / n + 1/2) onto the target path, angle by line fit",
    )
    registry.add(
        "task", "rope_reshape",
        factory="manipipe.core.components.rope_reshape:RopeReshapeTask", config=RopeReshapeConfig,
        description="Rope reshaping: target library, Eq. 3 reward (k = 10), success when rho > 0.9",
    )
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
