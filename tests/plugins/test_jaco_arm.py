"""The Kinova JACO arm (``arm: {name: jaco}``) on the real MuJoCo and PyBullet: home, IK, a planned path, a grasp.

The model comes from the cache ``python -m manipipe.core.scenes.jaco_assets fetch`` fills (``make venv``).
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest
from pydantic import ValidationError

from manipipe.core.errors import InvalidInputError
from manipipe.core.scenes import jaco_assets
from manipipe.core.scenes.description import ArmConfig, CameraConfig, RigidObject, SceneDescription
from manipipe.core.scenes.robot_descriptions import arm_description
from manipipe.core.testing import check_component
from manipipe.core.testing.simulator_checks import contract_scene_description
from manipipe.core.types import Pose
from manipipe.plugins.planners.ompl.planner import OMPLPlanner
from manipipe.plugins.simulators import mujoco, pybullet
from manipipe.registry import get_registry

ENGINES = ["mujoco", "pybullet"]
CUBE = 0.025  # half size of the free cube (a 5 cm object)
BASE = (0.0, -0.35)  # the default mount: 0.1 m outside the view's -y edge, facing +y (the table)


def _jaco(**fields) -> ArmConfig:
    """``ArmConfig(name="jaco")``; until the spec's ``name`` admits it (test_a_spec_can_name_jaco), set unvalidated."""
    try:
        return ArmConfig(name="jaco", **fields)
    except ValidationError:
        return ArmConfig(**fields).model_copy(update={"name": "jaco"})


def _scene(engine, *, objects=(), arm=None):
    description = SceneDescription(name="jaco", cable=None, robot="arm", arm=arm or _jaco(),
                                   camera=CameraConfig(width=160, height=100), objects=tuple(objects))
    return get_registry().build("simulator", engine, {}).create_scene(description, seed=0)


@pytest.fixture(params=ENGINES)
def scene(request):
    live = _scene(request.param)
    live.reset(seed=1)
    yield live
    live.close()


def _top_down(x, y, z, yaw=0.0):
    return Pose.from_xyz_yaw(float(x), float(y), float(z), yaw=float(yaw))


def test_a_spec_can_name_jaco():
    assert ArmConfig(name="jaco").name == "jaco"  # core/scenes/description.py: name: Literal["panda", "jaco"]


def test_a_missing_cache_names_the_command_that_fetches_it(tmp_path, monkeypatch):
    monkeypatch.setenv("MANIPIPE_CACHE", str(tmp_path))
    description = arm_description("jaco")
    for ask in (lambda: description.path, description.urdf_path):
        with pytest.raises(InvalidInputError, match=r"python -m manipipe\.core\.scenes\.jaco_assets fetch"):
            ask()
    fake = tmp_path / "dm_control-1.0.50-py3-none-any.whl"
    fake.write_bytes(b"not the wheel")
    with pytest.raises(RuntimeError, match="SHA-256"):
        jaco_assets.fetch(wheel=fake)


def test_both_engines_see_the_same_kinematics():
    from manipipe.plugins.simulators.mujoco.arm_model import MujocoArmKinematics, standalone_arm_model
    from manipipe.plugins.simulators.pybullet.arm import PybulletArmTwin

    description = arm_description("jaco")
    mj = MujocoArmKinematics(standalone_arm_model(description), description)
    pb = PybulletArmTwin(description, base=(0.0, 0.0, 0.0), yaw=0.0, boxes=[])
    try:
        np.testing.assert_allclose(pb.joint_limits, mj.joint_limits, atol=1e-6)
        rng = np.random.default_rng(0)
        for _ in range(50):
            q = rng.uniform(mj.joint_limits[:, 0], mj.joint_limits[:, 1])
            (a, ra), (b, rb) = mj.forward(q), pb.forward(q)
            assert np.linalg.norm(a - b) < 1e-5 and np.abs(ra - rb).max() < 1e-5
    finally:
        pb.close()


def test_the_fingers_open_and_close_and_the_finger_box_lies_between_the_open_fingertips():
    import mujoco

    from manipipe.plugins.simulators.mujoco.arm_model import standalone_arm_model

    description = arm_description("jaco")
    closed, opened = description.finger_joint_values
    assert description.finger_joint(0.0) == pytest.approx(closed)
    assert description.finger_joint(description.finger_open) == pytest.approx(opened)
    assert arm_description("panda").finger_joint(0.02) == 0.02  # the panda's opening is its joint value
    assert arm_description("panda").finger_box_fields(0.015) == {"across": 0.04, "length": 0.03}
    across = description.finger_box[0]
    model = standalone_arm_model(description)
    data = mujoco.MjData(model)
    frame = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "arm/" + description.grasp_frame)
    for name in description.finger_joints:
        data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "arm/" + name)]] = opened
    mujoco.mj_kinematics(model, data)
    rotation = data.xmat[frame].reshape(3, 3)
    for i in (1, 2, 3):  # every open fingertip lies beyond the box across the opening, by at least a 4 cm object
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"arm/hand_finger_tip_{i}")
        mesh = model.geom_dataid[g]
        vertices = model.mesh_vert[model.mesh_vertadr[mesh]:model.mesh_vertadr[mesh] + model.mesh_vertnum[mesh]]
        world = data.geom_xpos[g] + vertices @ data.geom_xmat[g].reshape(3, 3).T
        local = (world - data.xpos[frame]) @ rotation
        assert np.abs(local[:, 1]).min() > across + 0.02


@pytest.mark.parametrize("engine", ENGINES)
def test_the_jaco_scene_passes_the_simulator_kit(engine):
    params = {"mujoco": mujoco.CONTRACT_PARAMS, "pybullet": pybullet.CONTRACT_PARAMS}[engine]
    simulator = get_registry().build("simulator", engine, copy.deepcopy(params))
    simulator.contract_scene = lambda seed: dataclasses.replace(contract_scene_description(seed, robot="arm"),
                                                                arm=_jaco())
    check_component(simulator)


@pytest.mark.parametrize("engine", ENGINES)
def test_home_is_valid_and_out_of_the_cameras_view(engine):
    with_arm = _scene(engine)
    bare = get_registry().build("simulator", engine, {}).create_scene(
        SceneDescription(name="jaco", cable=None, camera=CameraConfig(width=160, height=100)), seed=0)
    try:
        seen, empty = with_arm.reset(seed=1), bare.reset(seed=1)
        arm = with_arm.robot
        assert arm.kind == "arm" and arm.dof == 6
        np.testing.assert_allclose(arm.joint_positions(), arm_description("jaco").home, atol=1e-9)
        assert arm.is_state_valid(arm.home)
        np.testing.assert_array_equal(seen.image().rgb, empty.image().rgb)
    finally:
        with_arm.close()
        bare.close()


def test_ik_reaches_top_down_targets_over_the_table_within_a_millimetre(scene):
    arm = scene.robot
    rng = np.random.default_rng(5)
    # 0.45-0.65 m in front of the base (where a belt would run; nearer, 0.35-0.45 m, top-down poses come close to
    # the wrist's singularity, joint_5 = 0), 0.4 m across, 3-15 cm up, any yaw
    for _ in range(10):
        target = _top_down(rng.uniform(-0.2, 0.2), BASE[1] + rng.uniform(0.45, 0.65), rng.uniform(0.03, 0.15),
                           rng.uniform(-1.5, 1.5))
        q = arm.inverse_kinematics(target, seed=arm.home)
        assert q is not None, target
        reached = arm.forward_kinematics(q)
        assert np.linalg.norm(reached.position - target.position) < 1e-3
        assert abs(float(np.dot(reached.quaternion, target.quaternion))) > math.cos(1e-3)  # within 2 mrad
        assert arm.is_state_valid(q)


def test_an_ompl_path_from_home_executes_and_ends_on_the_goal(scene):
    arm = scene.robot
    goal = _top_down(0.1, BASE[1] + 0.55, 0.12, 0.3)
    plan = OMPLPlanner({"seed": 2, "time_limit": 10.0}).plan(robot=arm, start=arm.joint_positions(), goal=goal)
    assert plan.solved and plan.path is not None, plan.message
    assert arm.is_path_collision_free(plan.path, resolution=0.002)
    executed = arm.execute_path(plan.path)
    assert executed.success, executed.message
    assert np.linalg.norm(arm.end_effector_pose().position - goal.position) < 1e-3
    assert arm.go_home().success
    np.testing.assert_allclose(arm.joint_positions(), arm.home, atol=1e-9)


@pytest.mark.parametrize("engine", ENGINES)
def test_closing_attaches_a_free_cube_between_the_fingers_and_lifts_it(engine):
    """Needs the scene's ``graspable()`` to list free objects (MuJoCo's simulator.py)."""
    x, y = 0.05, BASE[1] + 0.55
    cube = RigidObject(name="cube", kind="box", size=(CUBE, CUBE, CUBE), position=(x, y, CUBE), collides=True,
                       mass=0.1)
    live = _scene(engine, objects=[cube])
    try:
        live.reset(seed=1)
        live.step(100)  # settle on the table
        arm = live.robot
        above = _top_down(x, y, 0.15)
        plan = OMPLPlanner({"seed": 3, "time_limit": 10.0}).plan(robot=arm, start=arm.joint_positions(), goal=above)
        assert plan.solved and plan.path is not None, plan.message
        assert arm.execute_path(plan.path).success
        beside = _top_down(x + 0.12, y, 0.15)  # the cube is not between the fingers here
        assert arm.move_to(beside, linear=True).success
        void = arm.close_gripper()
        assert void.attached is None and "void grasp" in void.message
        arm.open_gripper()
        assert arm.move_to(above, linear=True).success
        # The tool frame 4 cm up: the cube's centre (2.5 cm) is between the fingers, the closed tips stay clear.
        assert arm.move_to(_top_down(x, y, 0.04), linear=True).success
        held = arm.close_gripper()
        assert held.attached == "cube", held.message
        assert arm.is_state_valid(arm.joint_positions())  # the lift can be planned from here
        assert arm.move_to(_top_down(x, y, 0.2), linear=True).success
        live.step(50)
        lifted = live.observe().ground_truth.object_poses["cube"].position
        assert lifted[2] > 0.15 and np.linalg.norm(lifted[:2] - [x, y]) < 0.01
        arm.open_gripper()
        live.step(300)
        dropped = live.observe().ground_truth.object_poses["cube"].position
        assert abs(dropped[2] - CUBE) < 0.005  # it fell back on the table
    finally:
        live.close()
