"""The PyBullet simulator and its live scenes, compiled from a task's scene description.

A scene owns one DIRECT physics client (no GUI, no shared state with other scenes), the capsule
chain cable, the surface, the rigid objects and the robot. ``reset`` first restores the state saved right
after the world was built (Bullet keeps contact caches across steps: without this a reset would
depend on what ran before it; rebuilding the world instead would leak each reload of the table
texture, which ``resetSimulation`` does not free), then lays the cable where the description's
layout says (the same vertices the MuJoCo backend lays for the same seed and scenario) a few
millimetres above the surface and settles it; ``observe`` renders the overhead camera with
TinyRenderer and reads the cable mask from its segmentation buffer.

Ground-truth vertices are the capsules' end points in order (``segments + 1`` of them, interior
ones the mean of the two capsule ends that meet there), so they correspond one to one to the
MuJoCo cable's vertices.
"""

from __future__ import annotations

import contextlib
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from manipipe.core.camera import CameraModel
from manipipe.core.errors import InputError, InvalidInputError, ManipipeError
from manipipe.core.interfaces.simulator import Simulator
from manipipe.core.scenes.arm import FingerBox, ready_home
from manipipe.core.scenes.cable_layout import initial_heights
from manipipe.core.scenes.description import Belt, SceneDescription, SettleConfig
from manipipe.core.scenes.health import cable_fault
from manipipe.core.scenes.robot_descriptions import arm_description
from manipipe.core.scenes.sensor_log import SensorRecorder
from manipipe.core.scenes.settling import SettlingScene
from manipipe.core.types import (
    CameraImage,
    FloatArray,
    GoalContext,
    GroundTruth,
    Observation,
    Pose,
    Scenario,
    SceneHealth,
)
from manipipe.core.validation import integer

from .arm import PybulletArm, PybulletArmTwin, load_arm
from .config import PybulletConfig
from .gripper import PybulletFloatingGripper
from .model import (
    TABLE_THICKNESS,
    CableWorld,
    bending_torques,
    build_world,
    capsule_poses,
    cross,
    frames,
    import_pybullet,
)
from .rendering import TinyRenderer, flat_colour

__all__ = ["CAMERA", "PybulletScene", "PybulletSimulator", "Snapshot"]

p = import_pybullet()

CAMERA = "top"
"""Name of the overhead camera (the MuJoCo backend's name too)."""


@dataclass(frozen=True)
class Snapshot:
    """A saved state of a scene (:meth:`PybulletScene.save_state`): Bullet's state, the clock, the gripper."""

    state: int
    time: float
    gripper: FloatArray


class PybulletScene(SettlingScene):
    """A live PyBullet scene: a capsule-chain cable on a surface, rigid objects, an overhead camera, the robot.

    Args:
        config: the task's backend-neutral scene description.
        settings: the simulator's numerics (timestep, solver, joints, bending, ...).
        seed: the scene seed the description was made with (kept for reference).
    """

    config: SceneDescription
    settings: PybulletConfig

    def __init__(self, config: SceneDescription, *, settings: PybulletConfig, seed: int) -> None:
        self.config = config
        self.settings = settings
        self.seed = integer("seed", seed, minimum=0)
        self.camera: CameraModel = config.camera_model()
        self._time = 0.0
        self._centre = np.array([*config.camera.look_at, config.surface.height])
        self._flat_colour: tuple[int, int, int] | None = None
        self._footprint: NDArray[np.bool_] = np.zeros((config.camera.height, config.camera.width), dtype=bool)
        n = config.cable.segments if config.cable is not None else 0
        self._positions, self._quats = np.zeros((n, 3)), np.zeros((n, 4))
        self._velocities, self._omegas = np.zeros((n, 3)), np.zeros((n, 3))
        self._belt_velocity = {belt.name: (float(belt.velocity[0]), float(belt.velocity[1])) for belt in config.belts}
        """Each belt's surface velocity (set at every reset by the description's belt layout)."""
        self._clip = (0.05 * config.camera.distance, config.camera.distance + 1.0)
        """Near and far clipping distances (m) of the camera."""
        self._closed = True
        self.client: int = int(p.connect(p.DIRECT))
        if self.client < 0:
            raise ManipipeError("PyBullet cannot open a DIRECT physics client")
        self._closed = False
        try:
            self.world: CableWorld = build_world(settings, config, client=self.client)
            self._renderer = TinyRenderer(self.client, self.camera, config.lighting, near=self._clip[0],
                                          far=self._clip[1])
            self._flatten_table()
            self._initial = int(p.saveState(physicsClientId=self.client))
        except BaseException:
            self.close()
            raise
        try:
            self._gripper: PybulletFloatingGripper | PybulletArm = (
                self._build_arm() if config.robot == "arm" else PybulletFloatingGripper(self))
        except BaseException:
            self.close()
            raise
        self._rays: tuple[list[list[float]], list[list[float]], set[int], FloatArray] | None = None
        self._recorder: SensorRecorder | None = (
            SensorRecorder(config.sensor_sampling, config.ray_sensors, timestep=settings.timestep)
            if config.sensor_sampling is not None and config.ray_sensors else None)
        self._read()

    def _build_arm(self) -> PybulletArm:
        """Load the arm beside the view (live and in its kinematic twin, with the table), parked at home."""
        config = self.config
        description = arm_description(config.arm.name)
        base, yaw = config.arm_base()
        home = config.arm.home if config.arm.home is not None else description.home
        if len(home) != len(description.arm_joints):
            raise InvalidInputError(f"arm.home: {description.name} has {len(description.arm_joints)} arm joints, got "
                                    f"{len(home)} values")
        x, y = config.camera.look_at
        table = ((x, y, config.surface.height - TABLE_THICKNESS / 2.0),
                 (config.surface.size_x / 2.0, config.surface.size_y / 2.0, TABLE_THICKNESS / 2.0))
        twin = PybulletArmTwin(description, base=base, yaw=yaw, boxes=[table, *static_boxes(config)])
        body = load_arm(description, client=self.client, base=base, yaw=yaw)
        arm = PybulletArm(self, description, body=body, twin=twin, capsules=self.world.capsules.tolist(),
                          half_length=self.world.half_length, home=np.array(home, dtype=float),
                          timestep=self.settings.timestep, grasp_max_force=self.settings.grasp_max_force,
                          joint_speed=config.arm.joint_speed, tool_speed=config.gripper.speed,
                          clearance=config.arm.clearance,
                          fingers=FingerBox(**description.finger_box_fields(config.gripper.reach)))
        if config.arm.home_pose is not None:
            arm.home = ready_home(arm, config.arm.home_pose)
        arm.place(arm.home)
        self._initial = int(p.saveState(physicsClientId=self.client))  # the built world includes the parked arm
        return arm

    # ------------------------------------------------------------------ state access
    @property
    def robot(self) -> PybulletFloatingGripper | PybulletArm:
        """The floating gripper, or the arm (``robot: arm``)."""
        return self._gripper

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._closed

    @property
    def time(self) -> float:
        """Simulated seconds since the last reset."""
        return self._time

    def _read(self) -> None:
        """Cache every capsule's pose and velocity (after each step, reset or external change)."""
        client = self.client
        for i, body in enumerate(self.world.capsules.tolist()):
            position, quat = p.getBasePositionAndOrientation(body, physicsClientId=client)
            linear, angular = p.getBaseVelocity(body, physicsClientId=client)
            self._positions[i] = position
            self._quats[i] = quat
            self._velocities[i] = linear
            self._omegas[i] = angular

    def _flatten_table(self) -> None:
        """Hide a plain table's quad from TinyRenderer and let the renderer fill its pixels (see ``flat_table``)."""
        config = self.config
        if not (self.settings.flat_table and config.texture is None and not config.objects
                and not config.lighting.shadows):
            return
        table = self.world.table
        if self._flat_colour is None:
            self._flat_colour = flat_colour(self.client, self.camera, config.lighting, table, near=self._clip[0],
                                            far=self._clip[1])
            if self._flat_colour is None:
                return
            cam = self.camera
            u, v = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
            points = cam.pixel_to_plane(np.column_stack([u.ravel(), v.ravel()]), plane_z=config.surface.height)
            (x, y), size = config.camera.look_at, config.surface
            inside = (np.abs(points[:, 0] - x) <= size.size_x / 2.0) & (np.abs(points[:, 1] - y) <= size.size_y / 2.0)
            self._footprint = inside.reshape(cam.height, cam.width)
        p.changeVisualShape(table, -1, rgbaColor=[*config.surface.colour, 0.0], physicsClientId=self.client)
        self._renderer.set_flat_table(table, self._flat_colour, self._footprint)

    def refresh(self) -> None:
        """Re-read the bodies' state after changing it outside :meth:`step` (``resetBasePositionAndOrientation``)."""
        self._check_open()
        self._read()

    @property
    def cable_name(self) -> str:
        """The cable's name (its vertex ``i`` is ``<name>_<i>``)."""
        return self.config.cable_name

    def _ends(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Capsule start points, end points and axes, ``(S, 3)`` each."""
        axes, _ = frames(self._quats)
        offset = self.world.half_length * axes
        return self._positions - offset, self._positions + offset, axes

    def vertices(self) -> FloatArray:
        """``(N, 3)`` world positions of the cable's vertices: the capsules' end points, in order along the cable."""
        if not len(self._positions):
            return np.zeros((0, 3))
        starts, ends, _ = self._ends()
        out = np.empty((len(starts) + 1, 3))
        out[0] = starts[0]
        out[1:-1] = 0.5 * (ends[:-1] + starts[1:])
        out[-1] = ends[-1]
        return out

    def vertex_velocities(self) -> FloatArray:
        """``(N, 3)`` world velocities of the cable's vertices (rigid-body velocity of the capsule ends)."""
        if not len(self._positions):
            return np.zeros((0, 3))
        _, _, axes = self._ends()
        spin = cross(self._omegas, self.world.half_length * axes)
        starts, ends = self._velocities - spin, self._velocities + spin
        out = np.empty((len(starts) + 1, 3))
        out[0] = starts[0]
        out[1:-1] = 0.5 * (ends[:-1] + starts[1:])
        out[-1] = ends[-1]
        return out

    def vertex_speeds(self) -> FloatArray:
        """``(N,)`` speeds (m/s) of the cable's vertices."""
        return np.asarray(np.linalg.norm(self.vertex_velocities(), axis=1), dtype=np.float64)

    def fastest_vertex(self) -> float:
        """The largest cable vertex speed (m/s); 0 without a cable."""
        speeds = self.vertex_speeds()
        return float(speeds.max()) if speeds.size else 0.0

    def step(self, count: int = 1) -> None:
        """Advance physics by ``count`` timesteps, applying the cable's bending torques before each."""
        client, world, settings = self.client, self.world, self.settings
        bodies = world.capsules.tolist()
        bend = world.stiffness > 0.0 or world.twist_stiffness > 0.0 or world.joint_damping > 0.0
        robot = getattr(self, "_gripper", None)
        arm = robot if isinstance(robot, PybulletArm) else None
        recorder = getattr(self, "_recorder", None)
        substep = settings.timestep / world.substeps
        for k in range(count * world.substeps):
            if bend:
                axes, directors = frames(self._quats)
                torques = bending_torques(axes, directors, self._omegas, stiffness=world.stiffness,
                                          twist_stiffness=world.twist_stiffness, damping=world.joint_damping,
                                          tangent=settings.bending_law == "tangent")
                if np.all(np.isfinite(torques)):
                    for body, torque in zip(bodies, torques.tolist(), strict=True):
                        p.applyExternalTorque(body, -1, torque, p.WORLD_FRAME, physicsClientId=client)
            if arm is not None:
                arm.hold()
            if world.belt_bodies:
                self._drive_belts()
            p.stepSimulation(physicsClientId=client)
            if world.belt_bodies:
                self._pin_belts()
            if arm is not None:
                arm.hold()
            self._read()
            if recorder is not None and (k + 1) % world.substeps == 0:
                recorder.offer(self._time + (k + 1) * substep, self._ray_vector)
        self._time += count * settings.timestep

    def _drive_belts(self) -> None:
        """Move the belts' surfaces for the next Bullet step: each belt slab gets its surface velocity, pinned in place.

        PyBullet has no moving surfaces. A static slab given a velocity is a kinematic body whose
        velocity the contact solver uses; every body touching it also starts the step at that
        velocity (its vertical speed kept, no spin), so friction has nothing to undo. Measured: a
        box, a cylinder and a sphere ride a 0.1 m/s belt at 0.0998-0.0999 m/s. :meth:`_pin_belts`
        puts the slabs back after the step.
        """
        client = self.client
        for belt, body in zip(self.config.belts, self.world.belt_bodies, strict=True):
            vx, vy = self._belt_velocity[belt.name]
            velocity = [vx, vy, 0.0]
            self._pin_belt(belt, body)
            p.resetBaseVelocity(body, velocity, [0.0, 0.0, 0.0], physicsClientId=client)
            touching = {int(contact[2]) for contact in p.getContactPoints(bodyA=body, physicsClientId=client)}
            for other in touching - {body}:
                linear, _ = p.getBaseVelocity(other, physicsClientId=client)
                p.resetBaseVelocity(other, [velocity[0], velocity[1], linear[2]], [0.0, 0.0, 0.0],
                                    physicsClientId=client)

    def _pin_belt(self, belt: Belt, body: int) -> None:
        """Put a belt slab back at its own pose (the solver integrates its velocity over a step)."""
        centre = [belt.position[0], belt.position[1], belt.position[2] - belt.thickness / 2.0]
        p.resetBasePositionAndOrientation(body, centre, [0.0, 0.0, 0.0, 1.0], physicsClientId=self.client)

    def _pin_belts(self) -> None:
        """Every belt slab back at its own pose after a step."""
        for belt, body in zip(self.config.belts, self.world.belt_bodies, strict=True):
            self._pin_belt(belt, body)

    def _free_objects(self) -> dict[str, int]:
        """Body ids of the free objects (mass above 0), by name."""
        return {part.name: body for part, body in zip(self.config.objects, self.world.object_bodies, strict=True)
                if part.mass > 0.0}

    def _place_objects(self, rng: np.random.Generator, scenario: Scenario | None) -> None:
        """Put the free objects where the description's object layout says (their own poses without one)."""
        layout, free = self.config.object_layout, self._free_objects()
        if layout is None or not free:
            return
        for name, (position, quaternion) in layout(rng, scenario).items():
            if name not in free:
                raise InvalidInputError(f"scene {self.config.name!r}: the object layout places {name!r}, which is "
                                        f"not a free object (free: {', '.join(free)})")
            w, x, y, z = (float(c) for c in quaternion)
            p.resetBasePositionAndOrientation(free[name], [float(c) for c in position], [x, y, z, w],
                                              physicsClientId=self.client)
            p.resetBaseVelocity(free[name], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=self.client)

    def object_poses(self) -> dict[str, Pose]:
        """The free objects' poses (ground truth)."""
        poses = {}
        for name, body in self._free_objects().items():
            position, (x, y, z, w) = p.getBasePositionAndOrientation(body, physicsClientId=self.client)
            poses[name] = Pose(position=np.array(position, dtype=float), quaternion=np.array([w, x, y, z]))
        return poses

    def _ray_vector(self) -> FloatArray:
        """Every ray sensor's distance to the first thing on its ray, in the description's order (-1: nothing)."""
        rays = self.config.ray_sensors
        if self._rays is None:
            starts, ends = [], []
            for ray in rays:
                direction = np.asarray(ray.direction, dtype=float)
                direction = direction / max(float(np.linalg.norm(direction)), 1e-12)
                starts.append([float(v) for v in ray.origin])
                ends.append((np.asarray(ray.origin, dtype=float) + ray.max_range * direction).tolist())
            static = {self.world.table, *self.world.belt_bodies} | {
                body for part, body in zip(self.config.objects, self.world.object_bodies, strict=True)
                if part.mass <= 0.0}
            self._rays = (starts, ends, static, np.array([ray.max_range for ray in rays], dtype=float))
        starts, ends, static, ranges = self._rays
        hits = p.rayTestBatch(starts, ends, physicsClientId=self.client)
        seen = np.array([int(hit[0]) >= 0 and int(hit[0]) not in static for hit in hits], dtype=bool)
        fractions = np.array([float(hit[2]) for hit in hits], dtype=float)
        return np.where(seen, fractions * ranges, -1.0)

    def ray_readings(self) -> dict[str, FloatArray]:
        """Each ray sensor's distance to the first thing on its ray (-1 when nothing, or only a static body)."""
        rays = self.config.ray_sensors
        if not rays:
            return {}
        return {ray.name: np.array([value]) for ray, value in zip(rays, self._ray_vector(), strict=True)}

    def advance_clock(self, seconds: float) -> None:
        """Move the simulated clock on without stepping (a move the gripper makes over a still cable)."""
        self._time += float(seconds)

    def _check_open(self) -> None:
        if self._closed:
            raise ManipipeError("the PyBullet scene is closed; create a new one with Simulator.create_scene")

    # ------------------------------------------------------------------ reset
    def initial_shape(self, rng: np.random.Generator, scenario: Scenario | None) -> FloatArray:
        """The ``(N, 2)`` surface-plane vertex positions a reset lays the cable along (the description's layout)."""
        layout = self.config.layout
        if layout is None:
            raise InvalidInputError(f"scene {self.config.name!r}: the description has a cable but no layout")
        return layout(rng, scenario)

    def place(self, vertices: FloatArray) -> None:
        """Put the cable's capsules between the given ``(N, 3)`` vertices, at rest."""
        self._check_open()
        centres, quats = capsule_poses(np.asarray(vertices, dtype=float))
        client = self.client
        for body, centre, quat in zip(self.world.capsules.tolist(), centres.tolist(), quats.tolist(), strict=True):
            p.resetBasePositionAndOrientation(body, centre, quat, physicsClientId=client)
            p.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=client)
        self._read()

    def reset(self, *, seed: int, scenario: Scenario | None = None) -> Observation:
        """Restore the built world, lay the cable where the layout says for the seed and scenario, settle.

        What ran before (grasps, contacts, other resets) leaves no trace: a reset with a seed gives
        the same cable as the same reset in a fresh scene, bit for bit.
        """
        self._check_open()
        rng = np.random.default_rng(integer("seed", seed, minimum=0))
        shape = self.initial_shape(rng, scenario) if self.config.cable is not None else None
        self._gripper.open_gripper()
        p.restoreState(stateId=self._initial, physicsClientId=self.client)
        if isinstance(self._gripper, PybulletArm):
            self._gripper.place(self._gripper.home)
            self._gripper.reseed(seed)
        else:
            self._gripper._reset()
        self._time = 0.0
        self._place_objects(rng, scenario)
        if self.config.belts:
            self._belt_velocity = self.config.belt_velocities(rng, scenario)
        if shape is not None:
            z = initial_heights(self.config, shape, stack=self.settings.self_collision)
            self.place(np.column_stack([shape, z]))
        else:
            self._read()
        if self._recorder is not None:
            self._recorder.reset(seed=seed, time=self._time)
            self._recorder.offer(self._time, self._ray_vector)
        self.settle(max_time=self.config.settle.max_time)
        return self.observe()

    def save_state(self) -> Snapshot:
        """Save the physics state (bodies, velocities, contact caches), the clock and the gripper's pose.

        Restoring it repeats the run from here bit for bit.

        Raises:
            ManipipeError: When the gripper holds the cable (a grasp is not part of a snapshot).
        """
        self._check_open()
        if self._gripper.attached is not None:
            raise ManipipeError("open the gripper before saving the scene's state")
        state = int(p.saveState(physicsClientId=self.client))
        return Snapshot(state=state, time=self._time, gripper=self._gripper.joint_positions())

    def restore_state(self, snapshot: Snapshot) -> None:
        """Return to a state saved by :meth:`save_state` in this scene (the gripper opens)."""
        self._check_open()
        self._gripper.open_gripper()
        p.restoreState(stateId=snapshot.state, physicsClientId=self.client)
        self._restored(gripper=snapshot.gripper, time=snapshot.time)

    def _restored(self, *, gripper: FloatArray, time: float) -> None:
        """Put the gripper and the clock where a restored state has them, and read the bodies again."""
        if isinstance(self._gripper, PybulletArm):
            self._gripper.place(gripper)
        else:
            self._gripper._set(gripper)
        self._time = time
        self._read()

    def export_state(self) -> dict[str, Any]:
        """The snapshot of :meth:`save_state` as plain data: Bullet's world file (``saveBullet``) as bytes.

        Raises:
            ManipipeError: When the gripper holds the cable.
        """
        self._check_open()
        if self._gripper.attached is not None:
            raise ManipipeError("open the gripper before exporting the scene's state")
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "state.bullet"
            p.saveBullet(str(path), physicsClientId=self.client)
            world = np.frombuffer(path.read_bytes(), dtype=np.uint8).copy()
        return {"engine": "pybullet", "world": world, "time": float(self._time),
                "gripper": np.array(self._gripper.joint_positions(), dtype=float)}

    def import_state(self, state: Mapping[str, Any]) -> None:
        """Restore a state :meth:`export_state` exported from a scene built from the same description.

        Raises:
            InputError: The state is of another engine, or Bullet refuses it (a world with other bodies).
        """
        self._check_open()
        if state.get("engine") != "pybullet":
            raise InputError(f"the saved scene is a {state.get('engine')!r} scene, this one is PyBullet's")
        gripper = np.asarray(state["gripper"], dtype=float)
        if gripper.shape != np.shape(self._gripper.joint_positions()):
            raise InputError(f"the saved scene's gripper has {gripper.size} joints, this one "
                             f"{np.size(self._gripper.joint_positions())}: it was saved from another scene")
        self._gripper.open_gripper()
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "state.bullet"
            path.write_bytes(np.asarray(state["world"], dtype=np.uint8).tobytes())
            try:
                p.restoreState(fileName=str(path), physicsClientId=self.client)
            except p.error as error:
                raise InputError(f"Bullet cannot restore the saved scene ({error}): it was saved from another "
                                 f"scene") from None
        self._restored(gripper=gripper, time=float(state["time"]))

    def discard_state(self, snapshot: Snapshot) -> None:
        """Free Bullet's copy of a snapshot (it cannot be restored afterwards)."""
        self._check_open()
        p.removeState(snapshot.state, physicsClientId=self.client)

    # ------------------------------------------------------------------ physics
    @property
    def _stillness(self) -> SettleConfig:
        """The stillness criterion :meth:`settle` stops at (the scene config's ``settle``)."""
        return self.config.settle

    def fault(self) -> str | None:
        """Why the state is broken, or None when it is sound (see :meth:`health`)."""
        health = self.config.health
        state = (self._positions, self._quats, self._velocities, self._omegas)
        if not all(np.all(np.isfinite(a)) for a in state):
            return "the state has NaN or infinite values"
        if self.config.cable is None:
            return None
        rest = self.config.cable.segment_length
        starts, ends, _ = self._ends()
        gaps = np.linalg.norm(ends[:-1] - starts[1:], axis=1) / rest if len(starts) > 1 else np.zeros(1)
        widest = int(np.argmax(gaps))
        if gaps[widest] > health.max_stretch - 1.0:
            return (f"{self.config.cable_name} joint {widest + 1} is stretched open by {gaps[widest]:.3g} x the rest "
                    f"length (limit {health.max_stretch - 1.0:g})")
        return cable_fault(self.config, vertices=self.vertices(), speeds=self.vertex_speeds(), centre=self._centre)

    def health(self) -> SceneHealth:
        """NaN, a too-fast vertex, a torn joint or stretched segment, or a runaway vertex is a fault."""
        reason = self.fault()
        return SceneHealth(ok=reason is None, reason=reason or "")

    # ------------------------------------------------------------------ sensing
    def cable_mask(self, segmentation: NDArray[np.int32]) -> NDArray[np.bool_]:
        """The cable's pixels of a segmentation buffer (its capsules' body ids are consecutive; none without one)."""
        capsules = self.world.capsules
        if not len(capsules):
            return np.zeros(segmentation.shape, dtype=bool)
        return np.asarray((segmentation >= capsules[0]) & (segmentation <= capsules[-1]))

    def render_mask(self) -> NDArray[np.bool_]:
        """The ground-truth cable mask of the camera (from TinyRenderer's segmentation buffer)."""
        self._check_open()
        return self.cable_mask(self._renderer.render().segmentation)

    def observe(self) -> Observation:
        """The overhead RGB frame, the cable's vertices and its segmentation mask (the gripper has no body)."""
        self._check_open()
        frame = self._renderer.render()
        truth = GroundTruth(
            object_poses=self.object_poses(),
            cable_vertices=self.vertices() if self.config.cable is not None else None,
            cable_mask=self.cable_mask(frame.segmentation) if self.config.cable is not None else None,
            object_masks={group: np.isin(frame.segmentation, [self.world.object_bodies[i] for i in indices])
                          for group, indices in self.config.object_groups().items()},
            extras={
                "belt_velocities": dict(self._belt_velocity),
                "attached": self._gripper.holding,
                "gripper": self._gripper.joint_positions(),
                "vertex_speeds": self.vertex_speeds(),
            },
        )
        return Observation(images={CAMERA: CameraImage(rgb=frame.rgb, camera=self.camera)}, sensors=self.ray_readings(),
                           ground_truth=truth, table_height=self.config.surface.height, time=float(self._time),
                           sensor_history=None if self._recorder is None else self._recorder.series())

    def read_sensors(self) -> Observation:
        """The ray sensors' readings and time series, without rendering (what a controller polls)."""
        self._check_open()
        return Observation(sensors=self.ray_readings(), table_height=self.config.surface.height, time=float(self._time),
                           sensor_history=None if self._recorder is None else self._recorder.series())

    def goal_context(self) -> GoalContext:
        """The cable length (None without one), the surface area in view, the camera and the surface height."""
        cable = self.config.cable
        return GoalContext(cable_length=None if cable is None else cable.length, workspace=self.config.workspace(),
                           camera=self.camera, table_height=self.config.surface.height)

    def close(self) -> None:
        """Disconnect the physics client; calling it again does nothing."""
        if self._closed:
            return
        self._closed = True
        robot = getattr(self, "_gripper", None)
        if isinstance(robot, PybulletArm):
            robot.close()
        with contextlib.suppress(p.error):  # already disconnected (interpreter shutdown)
            p.disconnect(physicsClientId=self.client)

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown may have torn pybullet down already
            if not getattr(self, "_closed", True):
                self.close()


def static_boxes(config: SceneDescription) -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
    """``(centre, half extents)`` of the belts and the colliding static axis-aligned boxes: the arm's obstacles."""
    boxes = [((belt.position[0], belt.position[1], belt.position[2] - belt.thickness / 2.0),
              (belt.size[0] / 2.0, belt.size[1] / 2.0, belt.thickness / 2.0)) for belt in config.belts]
    for part in config.objects:
        if part.kind == "box" and part.collides and part.mass <= 0.0 and part.quaternion == (1.0, 0.0, 0.0, 0.0):
            boxes.append((part.position, (part.size[0], part.size[1], part.size[2])))
    return boxes


class PybulletSimulator(Simulator):
    """PyBullet backend: a capsule-chain cable on a surface, rigid objects, an overhead camera and the robot.

    Compiles :class:`PybulletScene` s from scene descriptions, each in its own DIRECT physics
    client; renders on the CPU with TinyRenderer and reads the ground-truth cable mask from
    its segmentation buffer.
    """

    Config = PybulletConfig
    config: PybulletConfig

    engine = "PyBullet"

    def _build_scene(self, description: SceneDescription, *, seed: int) -> PybulletScene:
        return PybulletScene(description, settings=self.config, seed=seed)
