"""Parameters of the ``pybullet`` simulator plugin (pydantic only: no PyBullet import)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from manipipe.core.interfaces.simulator import SimulatorConfig

__all__ = ["PybulletConfig"]


class PybulletConfig(SimulatorConfig):
    """How :class:`~manipipe.plugins.simulators.pybullet.simulator.PybulletSimulator` compiles and steps scenes.

    The scene itself (surface, cable, objects, camera, lights, robot, settling and health limits) is
    the task's backend-neutral :class:`~manipipe.core.scenes.description.SceneDescription`, the same
    one the ``mujoco`` plugin compiles; these fields are PyBullet's own numerics.
    """

    timestep: float = Field(default=1.0 / 240.0, gt=0.0, le=0.01, description="Physics timestep (s).")
    substeps: int | None = Field(
        default=None, ge=1, le=16,
        description="Bullet steps per timestep, each with fresh bending and twist torques; None picks the fewest that "
        "keep the explicit torques stable (1 for the default 35-segment rope, 3 for 80 segments).",
    )
    solver_iterations: int = Field(
        default=50, ge=1, le=1000, description="Constraint-solver iterations per step (numSolverIterations)."
    )
    joint_max_force: float = Field(
        default=1000.0, gt=0.0,
        description="Largest force (N) a point-to-point joint between two rope capsules may apply.",
    )
    grasp_max_force: float = Field(
        default=20.0, gt=0.0, description="Largest force (N) the grasp constraint may pull the held vertex with."
    )
    bending_scale: float = Field(
        default=1.0, ge=0.0, le=100.0,
        description="Multiplier on the joint bending stiffness derived from the cable's young "
        "(k = young * pi r^4 / 4 / segment length, N m/rad; 0: a limp chain).",
    )
    bending_law: Literal["tangent", "linear"] = Field(
        default="tangent",
        description="Joint bending moment: 'tangent' is the discrete elastic rod's (energy k/2 (2 tan(theta/2))^2, "
        "stiffer in tight folds, as MuJoCo's rod), 'linear' a plain spring k theta.",
    )
    twist_scale: float = Field(
        default=1.0, ge=0.0, le=100.0,
        description="Multiplier on the joint twist stiffness derived from the cable's young and poisson "
        "(G J / segment length, G = young / (2 (1 + poisson)), J = pi r^4 / 2); MuJoCo's rod twists too.",
    )
    bending_damping: float = Field(
        default=1.0e-6, ge=0.0,
        description="Damping (N m s/rad) of the relative angular velocity of neighbouring capsules; applied "
        "explicitly, so it is capped at 40 % of the largest stable value (axial inertia / (2 timestep)).",
    )
    rolling_friction: float = Field(
        default=0.0, ge=0.0, le=0.1,
        description="Rolling friction of the capsules (m). MuJoCo's condim-4 rope contacts have none (they ignore "
        "the cable's friction[2]), so neither has this backend by default.",
    )
    linear_damping: float = Field(
        default=0.0, ge=0.0, le=10.0,
        description="Linear damping of each capsule (Bullet's default 0.04; MuJoCo's rope vertices have none).",
    )
    angular_damping: float = Field(
        default=0.01, ge=0.0, le=10.0,
        description="Angular damping of each capsule: 0.01 makes a rope rolling sideways on the table slow down as "
        "MuJoCo's does (0.165 -> 0.15 m/s in 1 s).",
    )
    contact_breaking_threshold: float = Field(
        default=0.0002, gt=0.0, le=0.1,
        description="Distance (m) beyond which Bullet drops a cached contact point. Bullet's default 0.02 is three "
        "rope radii: a rolling capsule then keeps stale contacts and speeds up (measured: 0.18 -> 0.23 m/s in 1 s); "
        "0.2 mm keeps a rolling rope's speed.",
    )
    self_collision: bool = Field(
        default=True,
        description="Let the rope collide with itself (neighbouring capsules never do; crossings are stacked at "
        "reset).",
    )
    flat_table: bool = Field(
        default=True,
        description="Draw a plain, unshadowed table as a fill of its one shaded colour instead of a full-screen quad: "
        "the same pixels, ~5x faster frames at 960x600 (TinyRenderer spends most of a frame on the quad).",
    )
    yaw_speed: float = Field(default=3.0, gt=0.0, le=50.0, description="Gripper rotation speed (rad/s).")
    health_interval: int = Field(
        default=12, ge=1, le=10000, description="Physics steps between health checks while the gripper moves."
    )
