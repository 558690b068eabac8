"""The MJCF model of the ``rope_on_table`` scene, built from the backend-neutral config.

The rope is a 1D ``flexcomp`` (MuJoCo 4.0 has no ``composite``): ``segments + 1`` vertex bodies
``rope_<i>`` with three world-axis slide joints each, inextensible edges (edge equality), discrete
elastic-rod bending and contact friction. The floating gripper is a mocap body without collision
whose geom lives in a group the renderer never draws; one inactive ``connect`` equality is
re-targeted to the grasped vertex at run time. The table texture and the distractor layout
come from the backend-neutral :mod:`manipipe.core.scenes.appearance` (seeded numpy) and are
written into the model through :class:`mujoco.MjSpec`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from manipipe.core.scenes.appearance import Distractor, distractors, home_position, scene_appearance, table_texture
from manipipe.core.scenes.rope_on_table import RopeOnTableConfig

from .config import MujocoConfig
from .rendering import import_mujoco

__all__ = ["ARM_PREFIX", "CAMERA", "GRIPPER_GROUP", "ROPE", "Distractor", "RopeModel", "build_model", "distractors",
           "home_position", "table_texture"]

mujoco = import_mujoco()

ROPE = "rope"
"""Name of the flexcomp; its vertex bodies are ``rope_<i>``."""

CAMERA = "top"
"""Name of the overhead camera."""

GRIPPER = "gripper"
GRASP = "grasp"
GRIPPER_GROUP = 5
"""Geom group of the gripper's geom, which the renderer hides."""

TABLE_THICKNESS = 0.04
TABLE_AFFINITY = 3
"""The table collides with the rope (bit 1) and an arm's geoms (bit 2, :data:`.arm.ARM_COLLISION_BIT`)."""
ARM_PREFIX = "arm/"


def _f(value: float) -> str:
    return f"{float(value):.9g}"


def _v(values: Any) -> str:
    return " ".join(_f(v) for v in values)


@dataclass(frozen=True)
class RopeModel:
    """A compiled scene and the ids its live scene needs.

    Attributes:
        model: the ``mujoco.MjModel``.
        vertex_bodies: ``(N,)`` body ids of the rope's vertices, in order along the rope.
        vertex_qpos: ``(N, 3)`` qpos addresses of each vertex's x, y, z slide joints.
        vertex_dofs: ``(N, 3)`` dof addresses of the same joints.
        vertex_origin: ``(N, 3)`` world position of each vertex at zero slide (the body position).
        twist_qpos: qpos addresses of the rod's per-edge twist hinges.
        flex_id: id of the rope's flex.
        gripper_body: body id of the mocap gripper.
        gripper_mocap: its mocap index.
        grasp_eq: id of the ``connect`` equality that holds a grasped vertex.
        home: the gripper's home position, out of the camera's view.
        distractors: the distractor objects on the table.
        texture: the generated table texture, or None (plain table).
    """

    model: Any
    vertex_bodies: NDArray[np.int64]
    vertex_qpos: NDArray[np.int64]
    vertex_dofs: NDArray[np.int64]
    vertex_origin: NDArray[np.float64]
    twist_qpos: NDArray[np.int64]
    flex_id: int
    gripper_body: int
    gripper_mocap: int
    grasp_eq: int
    home: NDArray[np.float64]
    distractors: tuple[Distractor, ...]
    texture: NDArray[np.uint8] | None


# ----------------------------------------------------------------------------- MJCF
def _mjcf(settings: MujocoConfig, scene: RopeOnTableConfig, parts: tuple[Distractor, ...],
          textured: bool, home: NDArray[np.float64]) -> str:
    table, rope, camera, light = scene.table, scene.rope, scene.camera, scene.lighting
    x, y = camera.look_at
    spacing = rope.segment_length
    z_rope = table.height + rope.radius + 0.002
    table_look = 'material="table_mat"' if textured else f'rgba="{_v(table.colour)} 1"'
    selfcollide = "auto" if settings.self_collision else "none"
    direction = np.asarray(light.direction, dtype=float)
    direction = direction / max(float(np.linalg.norm(direction)), 1e-12)
    light_pos = (x, y, table.height + camera.distance)
    geoms = []
    for i, part in enumerate(parts):
        geoms.append(f'<geom name="distractor_{i}" type="{part.kind}" size="{_v(part.size)}" pos="{_v(part.position)}" '
                     f'quat="{_v(part.quaternion)}" rgba="{_v(part.rgba)}" contype="0" conaffinity="0" group="1"/>')
    distractor_xml = "\n    ".join(geoms)
    return f"""<mujoco model="rope_on_table">
  <compiler autolimits="true"/>
  <option timestep="{_f(settings.timestep)}" integrator="discrete" solver="Newton" cone="elliptic"
          iterations="{settings.solver_iterations}" ls_iterations="{settings.ls_iterations}">
    <flag autoreset="disable"/>
  </option>
  <visual>
    <global offwidth="{camera.width}" offheight="{camera.height}"/>
    <headlight active="false" ambient="0 0 0" diffuse="0 0 0" specular="0 0 0"/>
    <quality shadowsize="{4096 if light.shadows else 1024}"/>
  </visual>
  <worldbody>
    <light name="sun" directional="true" pos="{_v(light_pos)}" dir="{_v(direction)}"
           ambient="{_v([light.ambient] * 3)}" diffuse="{_v([light.diffuse] * 3)}"
           specular="{_v([light.specular] * 3)}" castshadow="{str(light.shadows).lower()}"/>
    <camera name="{CAMERA}" pos="{_v((x, y, table.height + camera.distance))}" fovy="{_f(camera.fovy_deg)}"/>
    <geom name="table" type="box" size="{_v((table.size_x / 2, table.size_y / 2, TABLE_THICKNESS / 2))}"
          pos="{_v((x, y, table.height - TABLE_THICKNESS / 2))}" {table_look} conaffinity="{TABLE_AFFINITY}"
          friction="{_v((table.friction, 0.005, 0.0001))}"/>
    {distractor_xml}
    <flexcomp name="{ROPE}" type="grid" dim="1" count="{rope.segments + 1} 1 1"
              spacing="{_v((spacing, spacing, spacing))}" pos="{_v((x, y, z_rope))}"
              radius="{_f(rope.radius)}" mass="{_f(rope.mass)}" rgba="{_v(rope.colour)} 1">
      <edge equality="true" solref="{_f(settings.edge_timeconst)} 1"/>
      <elasticity young="{_f(rope.young)}" poisson="{_f(rope.poisson)}" damping="{_f(rope.damping)}"/>
      <contact condim="4" friction="{_v(rope.friction)}" selfcollide="{selfcollide}"/>
    </flexcomp>
    <body name="{GRIPPER}" mocap="true" pos="{_v(home)}">
      <geom name="fingers" type="box" size="0.004 0.012 0.02" pos="0 0 0.02" rgba="0.8 0.25 0.2 1"
            contype="0" conaffinity="0" group="{GRIPPER_GROUP}"/>
    </body>
  </worldbody>
  <equality>
    <connect name="{GRASP}" body1="{GRIPPER}" body2="world" anchor="0 0 0" active="false"
             solref="{_f(settings.grasp_timeconst)} 1"/>
  </equality>
</mujoco>
"""


def build_model(settings: MujocoConfig, scene: RopeOnTableConfig, *, seed: int) -> RopeModel:
    """Compile the scene; the texture and distractors are drawn from ``seed``.

    Raises:
        mujoco.FatalError / ValueError: when MuJoCo rejects the model (a bug, not bad input: the
            config validators keep parameters in range).
    """
    appearance = scene_appearance(scene, seed=seed)
    texture, parts = appearance.texture, appearance.distractors
    textured = texture is not None
    home = home_position(scene)
    spec = mujoco.MjSpec.from_string(_mjcf(settings, scene, parts, textured, home))
    if texture is not None:
        size = texture.shape[0]
        tex = spec.add_texture(name="table_tex", type=mujoco.mjtTexture.mjTEXTURE_2D, width=size, height=size,
                               nchannel=3)
        tex.data = texture.tobytes()
        mat = spec.add_material(name="table_mat")
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "table_tex"
        mat.texrepeat = [1.0, 1.0]
        mat.specular = 0.1
        mat.rgba = [1.0, 1.0, 1.0, 1.0]
    if scene.robot == "arm":
        from manipipe.core.scenes.robot_descriptions import arm_description

        from .arm import add_arm

        base, yaw = scene.arm_base()
        add_arm(spec, arm_description(scene.arm.name), base=np.array(base), yaw=yaw, prefix=ARM_PREFIX)
    model = spec.compile()
    return _index(model, scene, home=home, parts=parts, texture=texture)


def _index(model: Any, scene: RopeOnTableConfig, *, home: NDArray[np.float64], parts: tuple[Distractor, ...],
           texture: NDArray[np.uint8] | None) -> RopeModel:
    obj = mujoco.mjtObj
    n = scene.rope.segments + 1
    bodies = np.array([mujoco.mj_name2id(model, obj.mjOBJ_BODY, f"{ROPE}_{i}") for i in range(n)], dtype=np.int64)
    if np.any(bodies < 0):
        raise RuntimeError(f"the compiled model lacks rope vertex bodies {ROPE}_0..{ROPE}_{n - 1}")
    qpos = np.zeros((n, 3), dtype=np.int64)
    dofs = np.zeros((n, 3), dtype=np.int64)
    for i, body in enumerate(bodies):
        first, count = int(model.body_jntadr[body]), int(model.body_jntnum[body])
        if count != 3:
            raise RuntimeError(f"rope vertex body {ROPE}_{i} has {count} joints, expected 3 slide joints")
        for axis in range(3):
            joint = first + axis
            if not np.allclose(model.jnt_axis[joint], np.eye(3)[axis]):
                raise RuntimeError(f"rope vertex {i}: slide joint {axis} is not along world axis {axis}")
            qpos[i, axis] = model.jnt_qposadr[joint]
            dofs[i, axis] = model.jnt_dofadr[joint]
    twist = []
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, obj.mjOBJ_JOINT, j) or ""
        if name.startswith(f"{ROPE}_twist"):
            twist.append(int(model.jnt_qposadr[j]))
    gripper = mujoco.mj_name2id(model, obj.mjOBJ_BODY, GRIPPER)
    return RopeModel(
        model=model, vertex_bodies=bodies, vertex_qpos=qpos, vertex_dofs=dofs,
        vertex_origin=np.array(model.body_pos[bodies], dtype=np.float64),
        twist_qpos=np.array(twist, dtype=np.int64),
        flex_id=mujoco.mj_name2id(model, obj.mjOBJ_FLEX, ROPE), gripper_body=gripper,
        gripper_mocap=int(model.body_mocapid[gripper]),
        grasp_eq=mujoco.mj_name2id(model, obj.mjOBJ_EQUALITY, GRASP), home=home,
        distractors=parts, texture=texture,
    )
