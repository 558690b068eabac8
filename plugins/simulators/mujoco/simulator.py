"""The MuJoCo simulator and its live scenes, compiled from a task's scene description.

A scene holds one compiled model, its ``MjData``, the robot (floating gripper or arm) and a
lazily created offscreen renderer. ``reset`` lays the cable where the description's layout says
(for the reset's seed and scenario) a few millimetres above the surface and settles it;
``observe`` renders the overhead camera and the ground-truth cable mask.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from manipipe.core.camera import CameraModel
from manipipe.core.errors import InputError, InvalidInputError, ManipipeError
from manipipe.core.interfaces.simulator import Simulator
from manipipe.core.scenes.arm import ready_home
from manipipe.core.scenes.cable_layout import initial_heights
from manipipe.core.scenes.description import SceneDescription, SettleConfig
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

from .arm import GRASP_EQUALITY, FingerBox, MujocoArm
from .config import MujocoConfig
from .gripper import MujocoFloatingGripper
from .model import ARM_PREFIX, CAMERA, GRIPPER_GROUP, CableModel, build_model
from .rendering import OffscreenRenderer, import_mujoco

__all__ = ["MujocoScene", "MujocoSimulator", "Snapshot"]

mujoco = import_mujoco()

_WARNINGS = ("mjWARN_BADQACC", "mjWARN_BADQPOS", "mjWARN_BADQVEL")


@dataclass(frozen=True)
class Snapshot:
    """A saved state of a scene (:meth:`MujocoScene.save_state`): MuJoCo's full physics state and warm start."""

    physics: FloatArray
    warmstart: FloatArray


# ----------------------------------------------------------------------------- the scene
class MujocoScene(SettlingScene):
    """A live MuJoCo scene: a flex cable on a surface, rigid objects, an overhead camera and the robot.

    Args:
        config: the task's backend-neutral scene description.
        settings: the simulator's numerics (timestep, solver, renderer backend, ...).
        seed: the scene seed the description was made with (kept for reference).
    """

    config: SceneDescription
    settings: MujocoConfig

    def __init__(self, config: SceneDescription, *, settings: MujocoConfig, seed: int) -> None:
        self.config = config
        self.settings = settings
        self.seed = integer("seed", seed, minimum=0)
        self.cable_model: CableModel = build_model(settings, config)
        self.model: Any = self.cable_model.model
        self.data: Any = mujoco.MjData(self.model)
        self.camera: CameraModel = config.camera_model()
        self._gripper: MujocoFloatingGripper | MujocoArm = (
            self._build_arm() if config.robot == "arm" else MujocoFloatingGripper(self))
        self._renderer: OffscreenRenderer | None = None
        self._closed = False
        self._centre = np.array([*config.camera.look_at, config.surface.height])
        self._warnings = [int(getattr(mujoco.mjtWarning, name)) for name in _WARNINGS]
        self._ray_adr: NDArray[np.int64] | None = None
        self._ray_range: FloatArray = np.zeros(0)
        self._recorder: SensorRecorder | None = (
            SensorRecorder(config.sensor_sampling, config.ray_sensors, timestep=float(self.model.opt.timestep))
            if config.sensor_sampling is not None and config.ray_sensors else None)
        if isinstance(self._gripper, MujocoArm):
            if config.arm.home_pose is not None:
                self._gripper.home = ready_home(self._gripper, config.arm.home_pose)
            self._gripper.place(self._gripper.home)
        mujoco.mj_forward(self.model, self.data)

    def _build_arm(self) -> MujocoArm:
        description = arm_description(self.config.arm.name)
        home = self.config.arm.home if self.config.arm.home is not None else description.home
        if len(home) != len(description.arm_joints):
            raise InvalidInputError(f"arm.home: {description.name} has {len(description.arm_joints)} arm joints, got "
                                    f"{len(home)} values")
        grasp = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_EQUALITY, GRASP_EQUALITY)
        return MujocoArm(self, description, home=np.array(home, dtype=float), prefix=ARM_PREFIX,
                         joint_speed=self.config.arm.joint_speed, tool_speed=self.config.gripper.speed,
                         clearance=self.config.arm.clearance,
                         grasp_eq=grasp, fingers=FingerBox(**description.finger_box_fields(self.config.gripper.reach)))

    # ------------------------------------------------------------------ state access
    @property
    def robot(self) -> MujocoFloatingGripper | MujocoArm:
        """The floating gripper, or the arm (``robot: arm``)."""
        return self._gripper

    def graspable(self) -> tuple[FloatArray, list[int], list[str]]:
        """What an arm's fingers can catch: positions, body ids and names.

        The cable's vertices (``<cable>_<i>``) first, then the free objects (by their names).
        """
        bodies = [int(b) for b in self.cable_model.vertex_bodies]
        names = [f"{self.config.cable_name}_{i}" for i in range(len(bodies))]
        positions = [self.vertices().reshape(-1, 3)]
        free = self.cable_model.free_bodies
        if free:
            bodies += [int(b) for b in free.values()]
            names += list(free)
            positions.append(np.array([self.data.xpos[b] for b in free.values()], dtype=float))
        return np.concatenate(positions), bodies, names

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._closed

    def vertices(self) -> FloatArray:
        """``(N, 3)`` world positions of the cable's vertices (from the current ``qpos``)."""
        rm = self.cable_model
        return np.asarray(rm.vertex_origin + self.data.qpos[rm.vertex_qpos], dtype=np.float64)

    def vertex_speeds(self) -> FloatArray:
        """``(N,)`` speeds (m/s) of the cable's vertices."""
        return np.asarray(np.linalg.norm(self.data.qvel[self.cable_model.vertex_dofs], axis=1), dtype=np.float64)

    def fastest_vertex(self) -> float:
        """The largest cable vertex speed (m/s); 0 without a cable."""
        speeds = self.vertex_speeds()
        return float(speeds.max()) if speeds.size else 0.0

    def step(self, count: int = 1) -> None:
        """Advance physics by ``count`` timesteps (an arm held where it is commanded at each; sensors sampled)."""
        recorder = self._recorder
        if isinstance(self._gripper, MujocoArm):
            for _ in range(count):
                self._gripper.hold()
                mujoco.mj_step(self.model, self.data)
                self._gripper.hold()
                if recorder is not None:
                    recorder.offer(float(self.data.time), self._ray_vector)
            return
        if recorder is None:
            mujoco.mj_step(self.model, self.data, count)
            return
        for _ in range(count):
            mujoco.mj_step(self.model, self.data)
            recorder.offer(float(self.data.time), self._ray_vector)

    def advance_clock(self, seconds: float) -> None:
        """Move the simulated clock on without stepping (a move the gripper makes over a still scene)."""
        self.data.time += seconds

    def _check_open(self) -> None:
        if self._closed:
            raise ManipipeError("the MuJoCo scene is closed; create a new one with Simulator.create_scene")

    # ------------------------------------------------------------------ reset
    def initial_shape(self, rng: np.random.Generator, scenario: Scenario | None) -> FloatArray:
        """The ``(N, 2)`` surface-plane vertex positions a reset lays the cable along (the description's layout)."""
        layout = self.config.layout
        if layout is None:
            raise InvalidInputError(f"scene {self.config.name!r}: the description has a cable but no layout")
        return layout(rng, scenario)

    def reset(self, *, seed: int, scenario: Scenario | None = None) -> Observation:
        """Lay the cable where the layout says for ``seed`` and ``scenario``, settle and observe."""
        self._check_open()
        rng = np.random.default_rng(integer("seed", seed, minimum=0))
        shape = self.initial_shape(rng, scenario) if self.config.cable is not None else None
        rm, model, data = self.cable_model, self.model, self.data
        mujoco.mj_resetData(model, data)
        self._gripper.open_gripper()
        model.eq_obj2id[rm.grasp_eq] = 0
        data.mocap_pos[rm.gripper_mocap] = rm.home
        data.mocap_quat[rm.gripper_mocap] = (1.0, 0.0, 0.0, 0.0)
        if isinstance(self._gripper, MujocoArm):
            self._gripper.place(self._gripper.home)
            self._gripper.reseed(seed)
        if shape is not None:
            z = initial_heights(self.config, shape, stack=self.settings.self_collision)
            data.qpos[rm.vertex_qpos] = np.column_stack([shape, z]) - rm.vertex_origin
        self._place_objects(rng, scenario)
        if self.config.belts:
            for name, velocity in self.config.belt_velocities(rng, scenario).items():
                model.geom_surfacevel[rm.belt_geoms[name], :2] = velocity
        mujoco.mj_forward(model, data)
        if self._recorder is not None:
            self._recorder.reset(seed=seed, time=float(data.time))
            self._recorder.offer(float(data.time), self._ray_vector)
        self.settle(max_time=self.config.settle.max_time)
        return self.observe()

    def _place_objects(self, rng: np.random.Generator, scenario: Scenario | None) -> None:
        """Put the free objects where the description's object layout says (their own poses without one)."""
        layout = self.config.object_layout
        if layout is None or not self.cable_model.free_qpos:
            return
        for name, (position, quaternion) in layout(rng, scenario).items():
            if name not in self.cable_model.free_qpos:
                raise InvalidInputError(f"scene {self.config.name!r}: the object layout places {name!r}, which is "
                                        f"not a free object (free: {', '.join(self.cable_model.free_qpos)})")
            adr = self.cable_model.free_qpos[name]
            self.data.qpos[adr:adr + 7] = np.concatenate([np.asarray(position, float), np.asarray(quaternion, float)])

    def object_poses(self) -> dict[str, Pose]:
        """The free objects' poses (ground truth)."""
        return {name: Pose(position=np.array(self.data.xpos[body], dtype=float),
                           quaternion=np.array(self.data.xquat[body], dtype=float))
                for name, body in self.cable_model.free_bodies.items()}

    def _ray_vector(self) -> FloatArray:
        """Every ray sensor's reading in the description's order (-1 when nothing is within its range)."""
        if self._ray_adr is None:
            rays = self.config.ray_sensors
            self._ray_adr = np.array([self.cable_model.sensor_adr[ray.name] for ray in rays], dtype=np.int64)
            self._ray_range = np.array([ray.max_range for ray in rays], dtype=float)
        values = np.array(self.data.sensordata[self._ray_adr], dtype=float)
        return np.where((values >= 0.0) & (values <= self._ray_range), values, -1.0)

    def ray_readings(self) -> dict[str, FloatArray]:
        """Each ray sensor's distance to the first thing on its ray (-1 when nothing is within its range)."""
        readings = {}
        for ray in self.config.ray_sensors:
            value = float(self.data.sensordata[self.cable_model.sensor_adr[ray.name]])
            readings[ray.name] = np.array([value if 0.0 <= value <= ray.max_range else -1.0])
        return readings

    def save_state(self) -> Snapshot:
        """Save the physics state and the solver's warm start; restoring it repeats the run bit for bit.

        The physics state is ``mjSTATE_FULLPHYSICS``: time, positions, velocities, mocap poses and
        equality flags.

        Raises:
            ManipipeError: When the gripper holds the cable (a grasp is not part of a snapshot).
        """
        self._check_open()
        if self._gripper.attached is not None:
            raise ManipipeError("open the gripper before saving the scene's state")
        physics = np.empty(mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
        mujoco.mj_getState(self.model, self.data, physics, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        warmstart = np.empty(mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_WARMSTART))
        mujoco.mj_getState(self.model, self.data, warmstart, mujoco.mjtState.mjSTATE_WARMSTART)
        return Snapshot(physics=physics, warmstart=warmstart)

    def restore_state(self, snapshot: Snapshot) -> None:
        """Return to a state saved by :meth:`save_state` in this scene (the gripper opens)."""
        self._check_open()
        self._gripper.open_gripper()
        mujoco.mj_setState(self.model, self.data, snapshot.physics, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        mujoco.mj_setState(self.model, self.data, snapshot.warmstart, mujoco.mjtState.mjSTATE_WARMSTART)
        if isinstance(self._gripper, MujocoArm):  # hold the arm where the snapshot has it
            self._gripper.place(self._gripper.joint_positions())
        mujoco.mj_forward(self.model, self.data)

    def export_state(self) -> dict[str, Any]:
        """The snapshot of :meth:`save_state` as plain arrays (MuJoCo's state vectors need no engine memory)."""
        snapshot = self.save_state()
        return {"engine": "mujoco", "physics": snapshot.physics.copy(), "warmstart": snapshot.warmstart.copy()}

    def import_state(self, state: Mapping[str, Any]) -> None:
        """Restore a state :meth:`export_state` exported from a scene of the same model.

        Raises:
            InputError: The state is of another engine or of a model of another size.
        """
        self._check_open()
        if state.get("engine") != "mujoco":
            raise InputError(f"the saved scene is a {state.get('engine')!r} scene, this one is MuJoCo's")
        physics, warmstart = (np.asarray(state[key], dtype=float) for key in ("physics", "warmstart"))
        sizes = (mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_FULLPHYSICS),
                 mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_WARMSTART))
        if (physics.shape, warmstart.shape) != ((sizes[0],), (sizes[1],)):
            raise InputError(f"the saved scene's state has {physics.size} + {warmstart.size} values, this model's "
                             f"{sizes[0]} + {sizes[1]}: it was saved from another scene")
        self.restore_state(Snapshot(physics=physics, warmstart=warmstart))

    # ------------------------------------------------------------------ physics
    @property
    def _stillness(self) -> SettleConfig:
        """The stillness criterion :meth:`settle` stops at (the scene config's ``settle``)."""
        return self.config.settle

    def fault(self) -> str | None:
        """Why the state is broken, or None when it is sound (see :meth:`health`)."""
        data = self.data
        if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
            return "the state has NaN or infinite values"
        for name, code in zip(_WARNINGS, self._warnings, strict=True):
            if int(data.warning[code].number) > 0:
                return f"MuJoCo raised {name} (the solver diverged)"
        if self.config.cable is None:
            return None
        return cable_fault(self.config, vertices=self.vertices(), speeds=self.vertex_speeds(), centre=self._centre)

    def health(self) -> SceneHealth:
        """NaN, a solver divergence warning, a too-fast vertex, a stretched segment or a runaway vertex is a fault."""
        reason = self.fault()
        return SceneHealth(ok=reason is None, reason=reason or "")

    # ------------------------------------------------------------------ sensing
    def _ensure_renderer(self) -> OffscreenRenderer:
        if self._renderer is None:
            self._renderer = OffscreenRenderer(
                self.model, width=self.config.camera.width, height=self.config.camera.height, camera=CAMERA,
                backend=self.settings.render_backend, shadows=self.config.lighting.shadows,
                hidden_groups=(GRIPPER_GROUP,), overlay=self._paint_bands if self._bands else None)
        return self._renderer

    @property
    def _bands(self) -> list[tuple[int, tuple[float, float, float]]]:
        """The banded cable's segments not of its base colour (the flex draws the base colour): index, colour."""
        cable = self.config.cable
        if cable is None or not cable.pattern:
            return []
        return [(i, colour) for i, colour in enumerate(cable.segment_colours()) if colour != cable.colour]

    def _paint_bands(self, scene: Any) -> None:
        """Draw the banded segments over the flex: a capsule per segment, a hair thicker, labelled as the flex.

        A MuJoCo flex has one colour; the bands are visual-only geoms added to the rendered scene, with the
        flex's object type, id and segmentation id, so the ground-truth mask covers them as the cable.
        """
        cable = self.config.cable
        assert cable is not None
        flex = int(mujoco.mjtObj.mjOBJ_FLEX)
        drawn = [g for g in scene.geoms[: scene.ngeom] if g.objtype == flex and g.objid == self.cable_model.flex_id]
        if not drawn:
            return
        segid, vertices = drawn[0].segid, self.vertices()
        for i, colour in self._bands:
            if scene.ngeom >= scene.maxgeom:
                return
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, int(mujoco.mjtGeom.mjGEOM_CAPSULE), np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                                np.array([*colour, 1.0], dtype=np.float32))
            mujoco.mjv_connector(geom, int(mujoco.mjtGeom.mjGEOM_CAPSULE), 1.04 * cable.radius, vertices[i],
                                 vertices[i + 1])
            geom.objtype, geom.objid, geom.segid = flex, self.cable_model.flex_id, segid
            geom.category = int(mujoco.mjtCatBit.mjCAT_DYNAMIC)
            scene.ngeom += 1

    def _group_geoms(self) -> dict[str, tuple[int, ...]]:
        """The geom ids of each group of rigid objects (``RigidObject.group``)."""
        objects = self.config.objects
        return {group: tuple(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, objects[i].name) for i in indices)
                for group, indices in self.config.object_groups().items()}

    def render_mask(self) -> NDArray[np.bool_]:
        """The ground-truth cable mask of the camera (segmentation render of the cable's flex; empty without one)."""
        self._check_open()
        if self.cable_model.flex_id < 0:
            return np.zeros((self.config.camera.height, self.config.camera.width), dtype=bool)
        mujoco.mj_forward(self.model, self.data)
        return self._ensure_renderer().mask(self.data, objtype=int(mujoco.mjtObj.mjOBJ_FLEX),
                                            objid=self.cable_model.flex_id)

    def observe(self) -> Observation:
        """The overhead RGB frame, the cable's vertices and its segmentation mask (the gripper is never drawn)."""
        self._check_open()
        renderer = self._ensure_renderer()
        mujoco.mj_forward(self.model, self.data)
        rgb = renderer.rgb(self.data)
        geom = int(mujoco.mjtObj.mjOBJ_GEOM)
        wanted: dict[str, tuple[int, tuple[int, ...] | None]] = {
            f"group:{group}": (geom, geoms) for group, geoms in self._group_geoms().items()}
        if self.cable_model.flex_id >= 0:
            wanted["cable"] = (int(mujoco.mjtObj.mjOBJ_FLEX), (self.cable_model.flex_id,))
        masks = renderer.masks(self.data, wanted) if wanted else {}
        truth = GroundTruth(
            object_poses=self.object_poses(),
            cable_vertices=self.vertices() if self.config.cable is not None else None,
            cable_mask=masks.get("cable"),
            object_masks={name.removeprefix("group:"): mask for name, mask in masks.items() if name != "cable"},
            extras={
                "belt_velocities": {name: tuple(float(v) for v in self.model.geom_surfacevel[geom, :2])
                                    for name, geom in self.cable_model.belt_geoms.items()},
                "attached": self._gripper.holding,
                "gripper": self._gripper.joint_positions(),
                "vertex_speeds": self.vertex_speeds(),
            },
        )
        return Observation(images={CAMERA: CameraImage(rgb=rgb, camera=self.camera)}, sensors=self.ray_readings(),
                           ground_truth=truth, table_height=self.config.surface.height, time=float(self.data.time),
                           sensor_history=None if self._recorder is None else self._recorder.series())

    def read_sensors(self) -> Observation:
        """The ray sensors' readings and time series, without rendering (what a controller polls)."""
        self._check_open()
        return Observation(sensors=self.ray_readings(), table_height=self.config.surface.height,
                           time=float(self.data.time),
                           sensor_history=None if self._recorder is None else self._recorder.series())

    def goal_context(self) -> GoalContext:
        """The cable length (None without one), the surface area in view, the camera and the surface height."""
        cable = self.config.cable
        return GoalContext(cable_length=None if cable is None else cable.length, workspace=self.config.workspace(),
                           camera=self.camera, table_height=self.config.surface.height)

    def close(self) -> None:
        """Free the renderer; calling it again does nothing."""
        if self._closed:
            return
        self._closed = True
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class MujocoSimulator(Simulator):
    """MuJoCo 4 backend: a 1D-flexcomp cable on a surface, rigid objects, an overhead camera, a robot.

    Compiles :class:`MujocoScene` s from scene descriptions; renders offscreen on the CPU (EGL or
    OSMesa, shadows off) and gives the ground-truth cable mask from a segmentation render.
    """

    Config = MujocoConfig
    config: MujocoConfig

    engine = "MuJoCo"

    def _build_scene(self, description: SceneDescription, *, seed: int) -> MujocoScene:
        return MujocoScene(description, settings=self.config, seed=seed)
