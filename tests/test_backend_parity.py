"""MuJoCo and PyBullet compile the same scene description: appearance, initial rope, camera and rope physics.

Rope parity, measured on the 2-core development machine (20-segment 0.5 m rope, 160x100 camera,
all other parameters the defaults of the shared scene config and of each backend), for the fixed
sequence of four pick-and-drops in :data:`MOVES` (world grasp and release points, through the
``pick`` / ``drop`` primitives, then ``go_home`` and ``settle``), comparing the two ropes' vertex
paths resampled to 64 key points:

============  ==========  ===========
after move    max (mm)    mean (mm)
============  ==========  ===========
reset         0.3         0.1
1             7.7         3.5
2             9.0         3.2
3             10.6        4.3
4             19.7        10.8
============  ==========  ===========

The test asserts max < 30 mm and mean < 15 mm after the sequence (and < 15 / 7 mm after the first
three moves), about 1.5x the measured values. Why this tolerance, and not 1 cm:

* It is the size of each engine's own discretisation error. Changing PyBullet's timestep from
  1/240 to 1/250 s moves its final rope by 13.9 mm (max) / 4.7 mm (mean), and by 17 mm after the
  third move; shifting the initial rope by 0.5 mm moves it by 5.7 / 3.1 mm. MuJoCo is steadier
  (4.0 / 1.9 mm for the shift, 1.8 / 0.8 mm for a 2.0 -> 1.9 ms timestep). A tolerance below
  about 1.5 cm would test PyBullet's step size, not the agreement of the two models.
* While the rope is held the two agree within 2-4 mm (lift, carry and lower, measured phase by
  phase). The differences grow after the release: the held part drops, and the bend and twist
  the rope stored while it was dragged relax by rolling it over the table, where neither engine
  has rolling resistance (MuJoCo's condim-4 contacts have none; PyBullet's capsules get none).
  How far a rope unrolls depends on model details: MuJoCo's rope is point masses at the vertices
  with soft contacts (it creeps at ~5 mm/s under 95 % of its friction limit), PyBullet's is rigid
  capsules with hard contacts and explicit rod torques.
* Single pick-and-drops from the same initial arc in ten directions end 7-44 mm apart (max;
  12 mm mean distance on average): 7 mm for sideways pulls, 2-4 cm for moves with a component
  along the rope, 3-8 cm when an end is pushed back into the rope (that leaves a standing arch
  whose collapse is a symmetry-breaking instability; the sequence here avoids it). For scale,
  1 cm is 12 px of the 960x600 camera and a fifth of a 10x16 grid cell.

What brought the engines this close (each measured against MuJoCo): twist stiffness in the
PyBullet rod (without it, 4.9 cm after the first move instead of 7.7 mm), the rod's tangent
bending law (an arch lowered onto the table: 19 -> 6 mm), the exact capsule inertia and a 0.2 mm
contact breaking threshold (a rope pushed sideways rolls at MuJoCo's speed instead of speeding
up), no linear damping and 0.01 angular damping (MuJoCo's rolling rope slows from 0.165 to
0.149 m/s in 1 s; PyBullet's from 0.168 to 0.154).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("pybullet")

from manipipe.core.components.primitives import DropPrimitive, PickPrimitive
from manipipe.core.types import Pose, Scenario, ShapeGoal
from manipipe.plugins.simulators.mujoco.model import build_model
from manipipe.plugins.simulators.mujoco.simulator import MujocoSimulator
from manipipe.plugins.simulators.pybullet.rendering import projection_matrix, view_matrix
from manipipe.plugins.simulators.pybullet.simulator import PybulletSimulator
from manipipe.plugins.tasks.rope_reshape.dlo.path import resample_path
from manipipe.plugins.tasks.rope_reshape.scene import build_scene, describe
from manipipe.plugins.tasks.rope_reshape.scene_config import RopeOnTableConfig

SCENE: dict[str, Any] = {"rope": {"segments": 20}, "camera": {"width": 160, "height": 100}}

MOVES: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = (
    ((-0.2, -0.0299), (-0.2, -0.1299)),       # the left end, 10 cm sideways
    ((0.2615, -0.116), (0.2615, -0.036)),     # the right end, 8 cm sideways
    ((0.0281, -0.0557), (0.0281, -0.1157)),   # the middle, 6 cm sideways
    ((-0.0816, -0.0942), (-0.1216, -0.1342)),  # a quarter along, 5.7 cm diagonally back
)
"""World (x, y) grasp and release points on the table: rope vertices 0, 20, 10 and 5 where the ropes are then."""

HELD = ("rope_0", "rope_20", "rope_10", "rope_5")

KEY_POINTS = 64
TOLERANCE_MAX = 0.030
TOLERANCE_MEAN = 0.015
TOLERANCE_MAX_THREE = 0.015
TOLERANCE_MEAN_THREE = 0.007


def _arc() -> Scenario:
    t = np.linspace(0.0, 1.0, 100)
    points = np.column_stack([-0.2 + 0.4 * t, 0.05 * np.sin(math.pi * t) - 0.03])
    goal = ShapeGoal(name="arc", points=points)
    return Scenario(name="arc", goal=goal, initial=goal)


def _both(scene: dict[str, Any] | None = None) -> tuple[MujocoSimulator, PybulletSimulator, RopeOnTableConfig]:
    """Both simulators and the rope scene params (:data:`SCENE` with ``scene`` merged in) they both compile."""
    return MujocoSimulator({}), PybulletSimulator({}), RopeOnTableConfig.model_validate({**SCENE, **(scene or {})})


def _distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(resample_path(a[:, :2], KEY_POINTS) - resample_path(b[:, :2], KEY_POINTS), axis=1)


def test_the_scene_is_the_tasks_and_both_plugins_refuse_it_as_their_own():
    from pydantic import ValidationError

    from manipipe.registry import get_registry

    params = {"scene": {"rope": {"segments": 12}, "appearance": {"table": "textured"}}}
    for name in ("mujoco", "pybullet"):
        with pytest.raises(ValidationError, match=r"task\.params\.scene"):
            get_registry().validate_params("simulator", name, params)
    task = get_registry().validate_params("task", "rope_reshape", params)
    assert task.scene.rope.segments == 12 and task.scene.appearance.table == "textured"


def test_both_backends_draw_the_same_appearance():
    mj, pb, config = _both({"appearance": {"table": "cluttered", "texture_size": 32, "distractors": 4}})
    try:
        described = describe(config, seed=5)
        built = build_model(mj.config, described)
        live = pb.create_scene(described, seed=5)
        assert described.texture is not None and np.array_equal(built.texture, described.texture)
        assert built.objects == live.config.objects == described.objects and len(described.objects) == 4
        assert len(live.world.object_bodies) == 4 and live.world.texture is not None
        again = describe(config, seed=5)  # one scene seed: the same table and clutter on every engine
        assert np.array_equal(again.texture, described.texture) and again.objects == described.objects
    finally:
        mj.close()
        pb.close()


def test_both_backends_lay_the_same_initial_rope():
    mj, pb, config = _both()
    try:
        a, b = build_scene(mj, config, seed=0), build_scene(pb, config, seed=0)
        for seed in (0, 1):
            va, vb = a.reset(seed=seed).ground_truth.cable_vertices, b.reset(seed=seed).ground_truth.cable_vertices
            assert va.shape == vb.shape == (21, 3)
            assert np.abs(va[:, :2] - vb[:, :2]).max() < 0.002
            assert np.abs(va[:, 2] - vb[:, 2]).max() < 0.001  # both rest on the table
    finally:
        mj.close()
        pb.close()


def test_both_cameras_are_the_camera_model():
    mj, pb, config = _both({"camera": {"width": 320, "height": 200, "look_at": (0.03, -0.02)}})
    try:
        scene = build_scene(mj, config, seed=0)
        camera = scene.camera
        points = np.array([[0.1, 0.05, 0.0], [-0.3, 0.2, 0.0], [0.25, -0.12, 0.03], [0.03, -0.02, 0.1]])
        expected = camera.project(points)
        # MuJoCo: a camera at cam_xpos looking down its -z with y up and the config's vertical field of view
        model, data = scene.model, scene.data
        assert model.cam_fovy[0] == pytest.approx(scene.config.camera.fovy_deg)
        rotation, origin = data.cam_xmat[0].reshape(3, 3), data.cam_xpos[0]
        local = (points - origin) @ rotation
        f = 0.5 * camera.height / math.tan(math.radians(model.cam_fovy[0]) / 2.0)
        mujoco_pixels = np.column_stack([camera.width / 2 + f * local[:, 0] / -local[:, 2],
                                         camera.height / 2 - f * local[:, 1] / -local[:, 2]])
        assert np.allclose(mujoco_pixels, expected, atol=1e-6)
        # PyBullet: the OpenGL matrices built from the same CameraModel
        cam = build_scene(pb, config, seed=0).camera
        assert cam == camera
        clip = (projection_matrix(cam, near=0.01, far=3.0, shift=(0.0, 0.0)) @ view_matrix(cam)
                @ np.column_stack([points, np.ones(len(points))]).T).T
        ndc = clip[:, :3] / clip[:, 3:]
        bullet_pixels = np.column_stack([(ndc[:, 0] + 1.0) / 2.0 * cam.width, (1.0 - ndc[:, 1]) / 2.0 * cam.height])
        assert np.allclose(bullet_pixels, expected, atol=1e-6)
    finally:
        mj.close()
        pb.close()


def test_the_same_world_points_land_on_both_masks():
    # An asymmetric L: a flipped or shifted camera on either backend would miss the other's rope.
    shape = np.array([[0.05, 0.05], [0.3, 0.05], [0.3, 0.2]])
    goal = ShapeGoal(name="L", points=shape)
    scenario = Scenario(name="L", goal=goal, initial=goal)
    mj, pb, config = _both({"rope": {"segments": 20, "length": 0.4}})
    try:
        a, b = build_scene(mj, config, seed=0).reset(seed=0, scenario=scenario), build_scene(pb, config, seed=0).reset(
            seed=0, scenario=scenario)
        masks = [a.ground_truth.cable_mask, b.ground_truth.cable_mask]
        camera = a.image().camera
        assert camera == b.image().camera
        for vertices in (a.ground_truth.cable_vertices, b.ground_truth.cable_vertices):
            for u, v in camera.project(vertices):
                for mask in masks:
                    assert mask[int(v), int(u)], (u, v)
        overlap = (masks[0] & masks[1]).sum() / (masks[0] | masks[1]).sum()
        assert overlap > 0.75, overlap
    finally:
        mj.close()
        pb.close()


def _run(simulator: MujocoSimulator | PybulletSimulator, config: RopeOnTableConfig,
         ) -> tuple[list[np.ndarray], list[str | None]]:
    pick, drop = PickPrimitive({}), DropPrimitive({})
    scene = build_scene(simulator, config, seed=0)
    shapes = [scene.reset(seed=0, scenario=_arc()).ground_truth.cable_vertices]
    held: list[str | None] = []
    z = scene.config.surface.height
    for (gx, gy), (rx, ry) in MOVES:
        robot = scene.robot
        result = pick.execute(robot=robot, target=Pose.from_xyz_yaw(gx, gy, z), planner=None)
        held.append(result.info.get("attached"))
        if result.success:
            assert drop.execute(robot=robot, target=Pose.from_xyz_yaw(rx, ry, z), planner=None).success
        robot.open_gripper()
        assert robot.go_home().success
        scene.settle(max_time=2.0)
        assert scene.health().ok, scene.health().reason
        shapes.append(scene.observe().ground_truth.cable_vertices)
    return shapes, held


def test_the_same_pick_and_drops_leave_both_ropes_in_the_same_place():
    mj, pb, config = _both()
    try:
        (a, held_a), (b, held_b) = _run(mj, config), _run(pb, config)
    finally:
        mj.close()
        pb.close()
    assert held_a == held_b == list(HELD)
    assert _distances(a[0], b[0]).max() < 0.002
    three, final = _distances(a[3], b[3]), _distances(a[-1], b[-1])
    assert three.max() < TOLERANCE_MAX_THREE and three.mean() < TOLERANCE_MEAN_THREE, (three.max(), three.mean())
    assert final.max() < TOLERANCE_MAX and final.mean() < TOLERANCE_MEAN, (final.max(), final.mean())
