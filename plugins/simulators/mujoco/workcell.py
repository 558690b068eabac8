"""A MuJoCo workcell: an arm before a table with box obstacles and free objects.

The smallest scene an arm plans in: planner contract checks, planner tests and the OMPL
benchmark use it, with the same arm, collision checker and path execution as the rope scene.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from manipipe.core.scenes.robot_descriptions import arm_description
from manipipe.core.types import FloatArray

from .arm import ARM_COLLISION_BIT, GRASP_EQUALITY, MujocoArm, add_arm
from .rendering import import_mujoco

__all__ = ["Box", "MujocoWorkcell"]

mujoco = import_mujoco()


@dataclass(frozen=True, kw_only=True)
class Box:
    """An axis-aligned box: centre and half extents (metres)."""

    name: str
    centre: tuple[float, float, float]
    half: tuple[float, float, float]


@dataclass(kw_only=True)
class MujocoWorkcell:
    """An arm at the origin, a table top at ``table_height`` before it, static boxes and free cubes.

    Attributes:
        arm_name: the arm's description (``panda``).
        table_height: height of the table top (m); the table spans x 0.25..0.85, y -0.4..0.4.
        obstacles: static boxes the arm must avoid.
        objects: free cubes (2 cm) on the table, by name and centre: what the fingers can catch.
    """

    arm_name: str = "panda"
    table_height: float = 0.0
    obstacles: Sequence[Box] = ()
    objects: Sequence[tuple[str, tuple[float, float, float]]] = ()
    timestep: float = 0.002
    model: Any = field(init=False)
    data: Any = field(init=False)
    arm: MujocoArm = field(init=False)

    def __post_init__(self) -> None:
        description = arm_description(self.arm_name)
        affinity = 1 | ARM_COLLISION_BIT
        h = self.table_height
        boxes = [f'<geom name="table" type="box" pos="0.55 0 {h - 0.02}" size="0.3 0.4 0.02" '
                 f'conaffinity="{affinity}" rgba="0.6 0.5 0.4 1"/>']
        boxes += [f'<geom name="{b.name}" type="box" pos="{" ".join(map(str, b.centre))}" '
                  f'size="{" ".join(map(str, b.half))}" conaffinity="{affinity}" rgba="0.8 0.2 0.2 1"/>'
                  for b in self.obstacles]
        cubes = [f'<body name="{name}" pos="{" ".join(map(str, centre))}"><freejoint/>'
                 f'<geom type="box" size="0.01 0.01 0.01" mass="0.05" conaffinity="{affinity}"/></body>'
                 for name, centre in self.objects]
        xml = f"""<mujoco model="workcell">
  <option timestep="{self.timestep}"/>
  <worldbody>{"".join(boxes)}{"".join(cubes)}</worldbody>
</mujoco>"""
        spec = mujoco.MjSpec.from_string(xml)
        add_arm(spec, description, base=np.zeros(3))
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        grasp = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_EQUALITY, GRASP_EQUALITY)
        self.arm = MujocoArm(self, description, home=np.array(description.home), grasp_eq=grasp)
        self.data.qpos[self.arm._qpos] = self.arm.home
        self.arm.open_gripper()
        mujoco.mj_forward(self.model, self.data)

    def step(self, count: int = 1) -> None:
        """Advance physics by ``count`` timesteps, the arm held where it is commanded."""
        for _ in range(count):
            self.arm.hold()
            mujoco.mj_step(self.model, self.data)
            self.arm.hold()

    def fault(self) -> str | None:
        """A non-finite state, or None."""
        if not (np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel))):
            return "the physics state is not finite"
        return None

    def graspable(self) -> tuple[FloatArray, list[int], list[str]]:
        """Positions, body ids and names of the free cubes."""
        names = [name for name, _ in self.objects]
        bodies = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name) for name in names]
        positions = np.array([self.data.xpos[b] for b in bodies], dtype=float).reshape(-1, 3)
        return positions, bodies, names
