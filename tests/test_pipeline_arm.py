"""The rope pipeline with the Panda arm on the real MuJoCo and PyBullet: simulator kit, view, planners."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from manipipe.core.pipeline import Pipeline
from manipipe.core.protocols import evaluation_scenarios
from manipipe.core.seeding import spawn_rng
from manipipe.core.spec import load_spec_text
from manipipe.core.testing import check_component
from manipipe.core.testing.simulator_checks import contract_scene_description
from manipipe.core.types import PlanStatus, Pose
from manipipe.plugins.planners.ik.planner import IKPlanner
from manipipe.plugins.planners.ompl.planner import OMPLPlanner
from manipipe.plugins.simulators import mujoco, pybullet
from manipipe.plugins.tasks.rope_reshape.scene import build_scene
from manipipe.registry import get_registry

ARM_SCENE = {"robot": "arm", "rope": {"segments": 20, "length": 0.4, "radius": 0.01},
             "camera": {"width": 160, "height": 100}, "settle": {"max_time": 1.0}}
ENGINES = {"mujoco": mujoco.CONTRACT_PARAMS, "pybullet": pybullet.CONTRACT_PARAMS}


@pytest.mark.parametrize("engine", sorted(ENGINES))
def test_the_arm_scene_passes_the_simulator_kit(engine):
    simulator = get_registry().build("simulator", engine, copy.deepcopy(ENGINES[engine]))
    simulator.contract_scene = lambda seed: contract_scene_description(seed, robot="arm")  # the kit's scene, an arm
    check_component(simulator)


@pytest.mark.parametrize("engine", sorted(ENGINES))
def test_the_arm_at_home_is_out_of_the_cameras_view(engine):
    registry = get_registry()
    plain = {k: v for k, v in ARM_SCENE.items() if k != "robot"}
    with_arm = build_scene(registry.build("simulator", engine, {}), ARM_SCENE, seed=1)
    without = build_scene(registry.build("simulator", engine, {}), plain, seed=1)
    try:
        seen, bare = with_arm.reset(seed=3), without.reset(seed=3)
        np.testing.assert_array_equal(seen.image().rgb, bare.image().rgb)
        arm = with_arm.robot
        assert arm.kind == "arm" and arm.is_state_valid(arm.joint_positions())
    finally:
        with_arm.close()
        without.close()


@pytest.mark.parametrize("engine", sorted(ENGINES))
@pytest.mark.parametrize("planner", ["ompl", "ik"])
def test_picks_and_drops_move_the_rope_through_the_planner(engine, planner):
    spec = {
        "name": "arm", "seed": 3,
        "simulator": {"plugin": engine},
        "perception": {"plugin": "threshold", "params": {"open_kernel": 0, "min_area_px": 10}},
        "representation": {"plugin": "grid_path", "params": {"target_width_m": 0.02}},
        "policy": {"plugin": "random_free_point"},
        "release": {"plugin": "projection"},
        # a wall-clock budget far above need: the test is about reaching, not speed (a busy machine must not fail it)
        "planner": {"plugin": planner, "params": {"time_limit": 60.0}},
        "task": {"plugin": "rope_reshape", "params": {"library_size": 4, "max_steps": 3, "scene": ARM_SCENE}},
        "evaluate": {"scenarios": 1, "max_steps": 3, "milestones": [3], "baselines": []},
    }
    resolved = load_spec_text(yaml.safe_dump(spec), file="<arm spec>")
    pipe = Pipeline(resolved)
    try:
        scenario = evaluation_scenarios(pipe, resolved.spec.evaluate)[0]
        before = pipe.reset(scenario)[0].ground_truth.cable_vertices
        episode = pipe.run_episode(scenario, rng=spawn_rng(0, "arm"), max_steps=3)
        after = pipe.scene.observe().ground_truth.cable_vertices
        picked = [s for s in episode.steps if "pick" in s.results and s.results["pick"].success]
        assert picked, [s.results.get("pick") for s in episode.steps]
        assert all("drop" in s.results and s.results["drop"].success for s in picked), \
            [s.results.get("drop") for s in picked]
        assert all(s.fault is None for s in episode.steps)
        assert float(np.max(np.linalg.norm(after - before, axis=1))) > 0.02  # the arm moved the rope
        arm = pipe.scene.robot
        np.testing.assert_allclose(arm.joint_positions(), arm.home, atol=1e-9)  # parked again
    finally:
        pipe.close()



@pytest.fixture(params=sorted(ENGINES))
def arm_scene(request):
    """A reset arm scene of each engine, closed afterwards."""
    scene = build_scene(get_registry().build("simulator", request.param, {}), ARM_SCENE, seed=1)
    scene.reset(seed=3)
    yield scene
    scene.close()


def test_ik_within_a_millimetre_clear_paths_and_failure_statuses_on_the_arm_scene(arm_scene):
    arm = arm_scene.robot
    rng = np.random.default_rng(5)
    for _ in range(15):  # top-down targets over the table in view
        target = Pose.from_xyz_yaw(float(rng.uniform(-0.2, 0.2)), float(rng.uniform(-0.12, 0.12)),
                                   float(rng.uniform(0.01, 0.1)), yaw=float(rng.uniform(-1.5, 1.5)))
        q = arm.inverse_kinematics(target)
        assert q is not None
        assert np.linalg.norm(arm.forward_kinematics(q).position - target.position) < 1e-3
    start = arm.joint_positions()
    approach = Pose.from_xyz_yaw(0.1, 0.05, 0.05, yaw=0.3)
    for planner in (OMPLPlanner({"seed": 2}), IKPlanner()):
        plan = planner.plan(robot=arm, start=start, goal=approach)
        assert plan.solved and plan.path is not None, (planner, plan.message)
        assert arm.is_path_collision_free(plan.path, resolution=0.002)
        assert np.linalg.norm(arm.forward_kinematics(plan.path[-1]).position - approach.position) < 1e-3
        sunk = planner.plan(robot=arm, start=start, goal=Pose.from_xyz_yaw(0.1, 0.05, -0.03))
        assert sunk.status is PlanStatus.GOAL_INVALID and sunk.path is None, (planner, sunk.message)
        far = planner.plan(robot=arm, start=start, goal=Pose.from_xyz_yaw(1.5, 0.0, 0.1))
        assert far.status is PlanStatus.NO_IK_SOLUTION and far.path is None, (planner, far.message)


def test_a_restored_snapshot_holds_the_arm_where_it_was_saved(arm_scene):
    scene, arm = arm_scene, arm_scene.robot
    assert arm.move_to(Pose.from_xyz_yaw(0.05, 0.0, 0.1)).success
    saved_at = arm.joint_positions()
    snapshot = scene.save_state()
    assert arm.go_home().success
    scene.restore_state(snapshot)
    scene.step(10)
    np.testing.assert_allclose(arm.joint_positions(), saved_at, atol=1e-9)
