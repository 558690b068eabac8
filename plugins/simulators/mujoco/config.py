"""Parameters of the ``mujoco`` simulator plugin (pydantic only: no MuJoCo import)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from manipipe.core.interfaces.simulator import SimulatorConfig

__all__ = ["MujocoConfig"]


class MujocoConfig(SimulatorConfig):
    """How :class:`~manipipe.plugins.simulators.mujoco.simulator.MujocoSimulator` compiles and steps scenes.

    The scene itself (surface, cable, objects, camera, lights, robot, settling and health limits) is
    the task's backend-neutral :class:`~manipipe.core.scenes.description.SceneDescription`; these
    fields are MuJoCo's own numerics.
    """

    timestep: float = Field(default=0.002, gt=0.0, le=0.01, description="Physics timestep (s).")
    render_backend: Literal["auto", "egl", "osmesa"] = Field(
        default="auto",
        description="Offscreen OpenGL backend: auto tries EGL then OSMesa; an existing MUJOCO_GL always wins.",
    )
    solver_iterations: int = Field(
        default=100, ge=1, le=1000, description="Maximum Newton solver iterations per step."
    )
    ls_iterations: int = Field(
        default=50, ge=1, le=1000, description="Maximum line-search iterations per solver iteration."
    )
    self_collision: bool = Field(
        default=True, description="Let the rope collide with itself (crossings are stacked at reset)."
    )
    grasp_timeconst: float = Field(
        default=0.01, gt=0.0, le=1.0,
        description="Time constant (s) of the grasp constraint: smaller holds the vertex tighter (>= 2 timesteps).",
    )
    edge_timeconst: float = Field(
        default=0.004, gt=0.0, le=1.0,
        description="Time constant (s) of the rope's edge-length equalities: smaller keeps segments closer to their "
        "rest length (>= 2 timesteps; 0.004 settles within 0.3 %, MuJoCo's default 0.02 within 12 %).",
    )
    yaw_speed: float = Field(default=3.0, gt=0.0, le=50.0, description="Gripper rotation speed (rad/s).")
    health_interval: int = Field(
        default=25, ge=1, le=10000, description="Physics steps between health checks while the gripper moves."
    )

    @model_validator(mode="after")
    def _stable_grasp(self) -> MujocoConfig:
        for name in ("grasp_timeconst", "edge_timeconst"):
            if getattr(self, name) < 2.0 * self.timestep:
                raise ValueError(
                    f"{name} ({getattr(self, name)}) must be at least 2 timesteps ({2.0 * self.timestep})"
                )
        return self
