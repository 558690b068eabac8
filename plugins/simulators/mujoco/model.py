"""The MJCF model of the ``rope_on_table`` scene, built from the backend-neutral config.

The rope is a 1D ``flexcomp`` (MuJoCo 4.0 has no ``composite``): ``segments + 1`` vertex bodies
``rope_<i>`` with three world-axis slide joints each, inextensible edges (edge equality), discrete
elastic-rod bending and contact friction. The floating gripper is a mocap body without collision
whose geom lives in a group the renderer never draws; one inactive ``connect`` equality is
re-targeted to the grasped vertex at run time. Textures are generated here with seeded numpy
noise and written into the model through :class:`mujoco.MjSpec`.
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from manipipe.core.scenes.rope_on_table import RopeOnTableConfig

from .config import MujocoConfig
from .rendering import import_mujoco

__all__ = ["CAMERA", "GRIPPER_GROUP", "ROPE", "Distractor", "RopeModel", "build_model", "distractors",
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
_ROPE_COLOUR_DISTANCE = 0.35
_TABLE_COLOUR_DISTANCE = 0.15


def _f(value: float) -> str:
    return f"{float(value):.9g}"


def _v(values: Any) -> str:
    return " ".join(_f(v) for v in values)


@dataclass(frozen=True)
class Distractor:
    """A visual distractor on the table: a MuJoCo geom type, half-sizes, pose and colour."""

    kind: str
    size: tuple[float, ...]
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    rgba: tuple[float, float, float, float]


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


# ----------------------------------------------------------------------------- appearance
def _smooth_noise(rng: np.random.Generator, size: int, cells: int) -> NDArray[np.float64]:
    """Value noise in [0, 1]: a ``cells`` x ``cells`` random lattice, smoothstep-interpolated to ``size`` px."""
    lattice = rng.random((cells + 1, cells + 1))
    t = np.linspace(0.0, float(cells), size, endpoint=False)
    i = np.minimum(t.astype(int), cells - 1)
    f = t - i
    f = f * f * (3.0 - 2.0 * f)
    rows = lattice[i][:, :] * (1.0 - f)[:, None] + lattice[i + 1] * f[:, None]
    out = rows[:, i] * (1.0 - f)[None, :] + rows[:, i + 1] * f[None, :]
    return np.asarray(out, dtype=np.float64)


def table_texture(size: int, rng: np.random.Generator) -> NDArray[np.uint8]:
    """A seeded wood-grain texture: warped growth rings along x plus fine noise, ``(size, size, 3)`` uint8.

    Tones stay light (well above the default dark rope) so the table is a confusing but fair background.
    """
    y, x = np.mgrid[0:size, 0:size] / float(size)
    warp = 0.25 * _smooth_noise(rng, size, 4) + 0.05 * _smooth_noise(rng, size, 16)
    cy = float(rng.uniform(-0.5, 1.5))
    rings = np.sqrt(((y - cy) * 1.0) ** 2 + ((x - 0.5) * 0.12) ** 2) + warp
    frequency = float(rng.uniform(9.0, 16.0))
    grain = 0.5 + 0.5 * np.sin(2.0 * math.pi * frequency * rings)
    grain = grain**2.5
    fine = _smooth_noise(rng, size, max(8, size // 4))
    light = np.array([0.80, 0.65, 0.47]) + rng.uniform(-0.05, 0.05, size=3)
    dark = light * float(rng.uniform(0.68, 0.78))
    t = np.clip(0.75 * grain + 0.25 * fine, 0.0, 1.0)[..., None]
    rgb = light * (1.0 - t) + dark * t
    return np.asarray(np.clip(rgb * 255.0 + 0.5, 0, 255), dtype=np.uint8)


def _colour_far_from(rng: np.random.Generator, avoid: list[tuple[tuple[float, float, float], float]],
                     ) -> tuple[float, float, float]:
    """A saturated random colour at least the given RGB distance from each colour to avoid."""
    colour = (0.9, 0.2, 0.2)
    for _ in range(200):
        hue, sat, val = float(rng.random()), float(rng.uniform(0.5, 1.0)), float(rng.uniform(0.55, 1.0))
        colour = colorsys.hsv_to_rgb(hue, sat, val)
        if all(float(np.linalg.norm(np.subtract(colour, c))) >= d for c, d in avoid):
            return colour
    return colour


def _yaw_quat(yaw: float) -> NDArray[np.float64]:
    return np.array([math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)])


def _quat_mul(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def distractors(scene: RopeOnTableConfig, rng: np.random.Generator) -> tuple[Distractor, ...]:
    """Seeded flat distractors lying in view: tiles (boxes), discs (cylinders) and thin wires (capsules).

    None is taller than the rope's radius, so the rope, which does not collide with them, always
    lies visibly on top; none has the rope's colour.
    """
    x0, x1, y0, y1 = scene.workspace()
    z = scene.table.height
    avoid = [(scene.rope.colour, _ROPE_COLOUR_DISTANCE), (scene.table.colour, _TABLE_COLOUR_DISTANCE)]
    flat = min(0.0015, 0.25 * scene.rope.radius)
    out: list[Distractor] = []
    for _ in range(scene.appearance.distractors):
        kind = ("box", "cylinder", "capsule")[int(rng.integers(3))]
        yaw = float(rng.uniform(-math.pi, math.pi))
        quat = _yaw_quat(yaw)
        if kind == "box":
            size: tuple[float, ...] = (float(rng.uniform(0.01, 0.035)), float(rng.uniform(0.006, 0.025)), flat)
            height = flat
            reach = math.hypot(size[0], size[1])
        elif kind == "cylinder":
            size = (float(rng.uniform(0.008, 0.025)), flat)
            height = flat
            reach = size[0]
        else:
            radius = float(rng.uniform(0.25, 0.45)) * scene.rope.radius
            size = (radius, float(rng.uniform(0.02, 0.08)))
            height = radius
            reach = size[1] + radius
            quat = _quat_mul(quat, np.array([math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]))
        margin = min(reach, 0.25 * (x1 - x0), 0.25 * (y1 - y0))
        position = (float(rng.uniform(x0 + margin, x1 - margin)), float(rng.uniform(y0 + margin, y1 - margin)),
                    z + height)
        colour = _colour_far_from(rng, avoid)
        out.append(Distractor(kind=kind, size=size, position=position,
                              quaternion=(float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3])),
                              rgba=(*colour, 1.0)))
    return tuple(out)


def home_position(scene: RopeOnTableConfig) -> NDArray[np.float64]:
    """Where the gripper parks: above the table's far (+y) edge, outside the camera's view."""
    x, y = scene.camera.look_at
    z = scene.table.height + max(0.15, 2.0 * scene.gripper.approach_height)
    z = min(z, scene.table.height + 0.5 * scene.camera.distance)
    _, half_view = (0.5 * v for v in scene.camera.view_extent())
    # The view shrinks linearly towards the camera; add a margin for the gripper's size.
    half_at_z = half_view * (scene.table.height + scene.camera.distance - z) / scene.camera.distance
    far_edge = max(y + 0.5 * scene.table.size_y, y + half_at_z + 0.05)
    return np.array([x, far_edge, z])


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
          pos="{_v((x, y, table.height - TABLE_THICKNESS / 2))}" {table_look}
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
    rng = np.random.default_rng(seed)
    look = scene.appearance.table
    textured = look in ("textured", "cluttered")
    texture = table_texture(scene.appearance.texture_size, rng) if textured else None
    parts = distractors(scene, rng) if look == "cluttered" else ()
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
