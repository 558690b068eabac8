"""The MJCF model of a scene description, compiled from its backend-neutral elements.

The cable is a 1D ``flexcomp`` (MuJoCo 4.0 has no ``composite``): ``segments + 1`` vertex bodies
``<cable name>_<i>`` with three world-axis slide joints each, inextensible edges (edge equality),
discrete elastic-rod bending and contact friction. The floating gripper is a mocap body without
collision whose geom lives in a group the renderer never draws; one inactive ``connect`` equality
is re-targeted to the grasped vertex at run time. Rigid objects are geoms (visual-only ones
collide with nothing); the surface's texture image is written into the model through
:class:`mujoco.MjSpec`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from manipipe.core.scenes.appearance import home_position
from manipipe.core.scenes.description import RigidObject, SceneDescription

from .config import MujocoConfig
from .rendering import import_mujoco

__all__ = ["ARM_PREFIX", "CAMERA", "GRIPPER_GROUP", "CableModel", "build_model", "home_position"]

mujoco = import_mujoco()

CAMERA = "top"
"""Name of the overhead camera."""

GRIPPER = "gripper"
GRASP = "grasp"
GRIPPER_GROUP = 5
"""Geom group of the gripper's geom, which the renderer hides."""

TABLE_THICKNESS = 0.04
TABLE_AFFINITY = 3
"""The surface collides with the cable (bit 1) and an arm's geoms (bit 2, :data:`.arm.ARM_COLLISION_BIT`)."""
FREE_AFFINITY = 3
"""A free object collides with the cable, the surface, other objects (bit 1) and an arm's geoms (bit 2)."""
ARM_PREFIX = "arm/"
BELT_TORSION = 0.05
BELT_ROLLING = 0.05
"""A belt's torsional and rolling friction (m): what lies on it rides it without spinning or rolling, as the
PyBullet belt carries it (a ball on a smooth belt would roll at 2/7 of its speed)."""


def _f(value: float) -> str:
    return f"{float(value):.9g}"


def _v(values: Any) -> str:
    return " ".join(_f(v) for v in values)


@dataclass(frozen=True)
class CableModel:
    """A compiled scene and the ids its live scene needs.

    Attributes:
        model: the ``mujoco.MjModel``.
        vertex_bodies: ``(N,)`` body ids of the cable's vertices, in order along it (none without a cable).
        vertex_qpos: ``(N, 3)`` qpos addresses of each vertex's x, y, z slide joints.
        vertex_dofs: ``(N, 3)`` dof addresses of the same joints.
        vertex_origin: ``(N, 3)`` world position of each vertex at zero slide (the body position).
        twist_qpos: qpos addresses of the rod's per-edge twist hinges.
        flex_id: id of the cable's flex (-1 without a cable).
        gripper_body: body id of the mocap gripper.
        gripper_mocap: its mocap index.
        grasp_eq: id of the ``connect`` equality that holds a grasped vertex.
        home: the gripper's home position, out of the camera's view.
        objects: the rigid objects.
        texture: the surface's texture image, or None (plain).
        free_qpos: qpos address of each free object's free joint (position, then quaternion), by name.
        free_bodies: body id of each free object, by name.
        sensor_adr: the ``sensordata`` address of each ray sensor, by name.
        belt_geoms: the geom id of each belt, by name.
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
    objects: tuple[RigidObject, ...]
    texture: NDArray[np.uint8] | None
    free_qpos: dict[str, int]
    free_bodies: dict[str, int]
    sensor_adr: dict[str, int]
    belt_geoms: dict[str, int]


# ----------------------------------------------------------------------------- MJCF
def _mesh_asset(part: RigidObject) -> str:
    """The MJCF ``<mesh>`` asset of a mesh object (its vertices and faces inline)."""
    vertices = np.ravel(np.asarray(part.vertices, dtype=float))
    faces = np.ravel(np.asarray(part.faces, dtype=np.int64))
    return f'<mesh name="{part.name}_mesh" vertex="{_v(vertices)}" face="{" ".join(str(int(i)) for i in faces)}"/>'


def _shape(part: RigidObject) -> str:
    """The MJCF shape attributes of a rigid object (a mesh refers to its asset)."""
    if part.kind == "mesh":
        return f'type="mesh" mesh="{part.name}_mesh"'
    return f'type="{part.kind}" size="{_v(part.size)}"'


def _mjcf(settings: MujocoConfig, scene: SceneDescription, parts: tuple[RigidObject, ...],
          textured: bool, home: NDArray[np.float64]) -> str:
    table, cable, camera, light = scene.surface, scene.cable, scene.camera, scene.lighting
    x, y = camera.look_at
    table_look = 'material="table_mat"' if textured else f'rgba="{_v(table.colour)} 1"'
    selfcollide = "auto" if settings.self_collision else "none"
    direction = np.asarray(light.direction, dtype=float)
    direction = direction / max(float(np.linalg.norm(direction)), 1e-12)
    light_pos = (x, y, table.height + camera.distance)
    # MuJoCo's camera looks along its -z with x to the image's right and y to its top: the pinhole
    # model's (OpenCV) x, and minus its y
    rotation = camera.model(table_height=table.height).world_from_camera[:3, :3]
    axes = (*rotation[:, 0], *(-rotation[:, 1]))
    geoms = []
    for part in parts:
        if part.mass > 0.0:
            continue  # a free body: below
        contact = 'contype="1" conaffinity="1"' if part.collides else 'contype="0" conaffinity="0"'
        geoms.append(f'<geom name="{part.name}" {_shape(part)} pos="{_v(part.position)}" '
                     f'quat="{_v(part.quaternion)}" rgba="{_v(part.rgba)}" {contact} group="1"/>')
    for part in parts:
        if part.mass > 0.0:
            geoms.append(f'<body name="{part.name}" pos="{_v(part.position)}" quat="{_v(part.quaternion)}">'
                         f'<freejoint name="{part.name}"/><geom name="{part.name}" {_shape(part)} '
                         f'mass="{_f(part.mass)}" rgba="{_v(part.rgba)}" conaffinity="{FREE_AFFINITY}" '
                         'group="1"/></body>')
    for belt in scene.belts:
        half = (belt.size[0] / 2, belt.size[1] / 2, belt.thickness / 2)
        centre = (belt.position[0], belt.position[1], belt.position[2] - belt.thickness / 2)
        geoms.append(f'<geom name="{belt.name}" type="box" size="{_v(half)}" pos="{_v(centre)}" '
                     f'rgba="{_v(belt.rgba)}" conaffinity="{TABLE_AFFINITY}" '
                     f'surfacevel="{_v((*belt.velocity, 0.0, 0.0, 0.0, 0.0))}" condim="6" '
                     f'friction="1 {_f(BELT_TORSION)} {_f(BELT_ROLLING)}"/>')
    for ray in scene.ray_sensors:
        geoms.append(f'<site name="{ray.name}" pos="{_v(ray.origin)}" zaxis="{_v(ray.direction)}" size="0.002" '
                     f'group="{GRIPPER_GROUP}"/>')
    distractor_xml = "\n    ".join(geoms)
    meshes = [_mesh_asset(part) for part in parts if part.kind == "mesh"]
    asset_xml = f"\n  <asset>{''.join(meshes)}</asset>" if meshes else ""
    rangefinders = "".join(f'<rangefinder name="{ray.name}" site="{ray.name}"/>' for ray in scene.ray_sensors)
    sensor_xml = f"\n  <sensor>{rangefinders}</sensor>" if rangefinders else ""
    cable_xml = ""
    if cable is not None:
        spacing = cable.segment_length
        z_cable = table.height + cable.radius + 0.002
        cable_xml = f"""<flexcomp name="{scene.cable_name}" type="grid" dim="1" count="{cable.segments + 1} 1 1"
              spacing="{_v((spacing, spacing, spacing))}" pos="{_v((x, y, z_cable))}"
              radius="{_f(cable.radius)}" mass="{_f(cable.mass)}" rgba="{_v(cable.colour)} 1">
      <edge equality="true" solref="{_f(settings.edge_timeconst)} 1"/>
      <elasticity young="{_f(cable.young)}" poisson="{_f(cable.poisson)}" damping="{_f(cable.damping)}"/>
      <contact condim="4" friction="{_v(cable.friction)}" selfcollide="{selfcollide}"/>
    </flexcomp>"""
    return f"""<mujoco model="{scene.name}">
  <compiler autolimits="true"/>
  <option timestep="{_f(settings.timestep)}" integrator="discrete" solver="Newton" cone="elliptic"
          iterations="{settings.solver_iterations}" ls_iterations="{settings.ls_iterations}">
    <flag autoreset="disable"/>
  </option>
  <visual>
    <global offwidth="{camera.width}" offheight="{camera.height}"/>
    <headlight active="false" ambient="0 0 0" diffuse="0 0 0" specular="0 0 0"/>
    <quality shadowsize="{4096 if light.shadows else 1024}"/>
  </visual>{asset_xml}
  <worldbody>
    <light name="sun" directional="true" pos="{_v(light_pos)}" dir="{_v(direction)}"
           ambient="{_v([light.ambient] * 3)}" diffuse="{_v([light.diffuse * c for c in light.colour])}"
           specular="{_v([light.specular] * 3)}" castshadow="{str(light.shadows).lower()}"/>
    <camera name="{CAMERA}" pos="{_v(camera.eye(table_height=table.height))}" xyaxes="{_v(axes)}"
            fovy="{_f(camera.fovy_deg)}"/>
    <geom name="table" type="box" size="{_v((table.size_x / 2, table.size_y / 2, TABLE_THICKNESS / 2))}"
          pos="{_v((x, y, table.height - TABLE_THICKNESS / 2))}" {table_look} conaffinity="{TABLE_AFFINITY}"
          friction="{_v((table.friction, 0.005, 0.0001))}"/>
    {distractor_xml}
    {cable_xml}
    <body name="{GRIPPER}" mocap="true" pos="{_v(home)}">
      <geom name="fingers" type="box" size="0.004 0.012 0.02" pos="0 0 0.02" rgba="0.8 0.25 0.2 1"
            contype="0" conaffinity="0" group="{GRIPPER_GROUP}"/>
    </body>
  </worldbody>
  <equality>
    <connect name="{GRASP}" body1="{GRIPPER}" body2="world" anchor="0 0 0" active="false"
             solref="{_f(settings.grasp_timeconst)} 1"/>
  </equality>{sensor_xml}
</mujoco>
"""


def build_model(settings: MujocoConfig, scene: SceneDescription) -> CableModel:
    """Compile the scene description.

    Raises:
        mujoco.FatalError / ValueError: when MuJoCo rejects the model (a bug, not bad input: the
            config validators keep parameters in range).
    """
    texture, parts = scene.texture, scene.objects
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


def _index(model: Any, scene: SceneDescription, *, home: NDArray[np.float64], parts: tuple[RigidObject, ...],
           texture: NDArray[np.uint8] | None) -> CableModel:
    obj = mujoco.mjtObj
    name = scene.cable_name
    n = 0 if scene.cable is None else scene.cable.segments + 1
    bodies = np.array([mujoco.mj_name2id(model, obj.mjOBJ_BODY, f"{name}_{i}") for i in range(n)], dtype=np.int64)
    if np.any(bodies < 0):
        raise RuntimeError(f"the compiled model lacks cable vertex bodies {name}_0..{name}_{n - 1}")
    qpos = np.zeros((n, 3), dtype=np.int64)
    dofs = np.zeros((n, 3), dtype=np.int64)
    for i, body in enumerate(bodies):
        first, count = int(model.body_jntadr[body]), int(model.body_jntnum[body])
        if count != 3:
            raise RuntimeError(f"cable vertex body {name}_{i} has {count} joints, expected 3 slide joints")
        for axis in range(3):
            joint = first + axis
            if not np.allclose(model.jnt_axis[joint], np.eye(3)[axis]):
                raise RuntimeError(f"cable vertex {i}: slide joint {axis} is not along world axis {axis}")
            qpos[i, axis] = model.jnt_qposadr[joint]
            dofs[i, axis] = model.jnt_dofadr[joint]
    twist = []
    for j in range(model.njnt):
        joint_name = mujoco.mj_id2name(model, obj.mjOBJ_JOINT, j) or ""
        if n and joint_name.startswith(f"{name}_twist"):
            twist.append(int(model.jnt_qposadr[j]))
    gripper = mujoco.mj_name2id(model, obj.mjOBJ_BODY, GRIPPER)
    return CableModel(
        model=model, vertex_bodies=bodies, vertex_qpos=qpos, vertex_dofs=dofs,
        vertex_origin=np.array(model.body_pos[bodies], dtype=np.float64).reshape(n, 3),
        twist_qpos=np.array(twist, dtype=np.int64),
        flex_id=mujoco.mj_name2id(model, obj.mjOBJ_FLEX, name) if n else -1, gripper_body=gripper,
        gripper_mocap=int(model.body_mocapid[gripper]),
        grasp_eq=mujoco.mj_name2id(model, obj.mjOBJ_EQUALITY, GRASP), home=home,
        objects=parts, texture=texture,
        free_qpos={part.name: int(model.jnt_qposadr[mujoco.mj_name2id(model, obj.mjOBJ_JOINT, part.name)])
                   for part in parts if part.mass > 0.0},
        free_bodies={part.name: mujoco.mj_name2id(model, obj.mjOBJ_BODY, part.name) for part in parts
                     if part.mass > 0.0},
        sensor_adr={ray.name: int(model.sensor_adr[mujoco.mj_name2id(model, obj.mjOBJ_SENSOR, ray.name)])
                    for ray in scene.ray_sensors},
        belt_geoms={belt.name: mujoco.mj_name2id(model, obj.mjOBJ_GEOM, belt.name) for belt in scene.belts},
    )
