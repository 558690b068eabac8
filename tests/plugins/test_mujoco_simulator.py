"""The MuJoCo simulator backend: model, camera, grasping, health, determinism and the simulator contract.

Real MuJoCo at small sizes (10-segment rope, 96x60 or 64x40 images, short settles). Rendering uses
the backend's own GL auto-selection (EGL, then OSMesa), which sets ``MUJOCO_GL`` itself.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

pytest.importorskip("mujoco")

from manipipe.core.camera import CameraModel
from manipipe.core.dlo.targets import make_shape
from manipipe.core.errors import InputError, ManipipeError
from manipipe.core.interfaces.simulator import SceneConfig
from manipipe.core.testing.checks import ContractViolationError
from manipipe.core.testing.simulator_checks import (
    SIMULATOR_CHECKS,
    check_simulator_observation,
    check_simulator_projection_matches_mask,
)
from manipipe.core.types import Goal, Pose, Scenario, ShapeGoal
from manipipe.plugins.simulators.mujoco import CONTRACT_PARAMS, MujocoConfig, rendering
from manipipe.plugins.simulators.mujoco.model import build_model
from manipipe.plugins.simulators.mujoco.simulator import (
    MujocoRopeScene,
    MujocoSimulator,
    chain_along,
)

SMALL: dict[str, Any] = {
    "rope": {"segments": 10},
    "camera": {"width": 96, "height": 60},
    "appearance": {"texture_size": 32},
    "settle": {"max_time": 1.0},
}


def _merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in extra.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def simulator(scene: dict[str, Any] | None = None, **params: Any) -> MujocoSimulator:
    return MujocoSimulator({"scene": _merge(SMALL, scene or {}), **params})


@pytest.fixture
def scene():
    sim = simulator()
    live = sim.create_scene(seed=0)
    yield live
    sim.close()


def pick_and_drop(live: MujocoRopeScene, k: int, destination: np.ndarray) -> list[Any]:
    """The paper's primitives with the scene's gripper params: approach, descend, grasp, lift, move, lower, release."""
    cfg = live.config
    robot = live.robot
    z, up, down = cfg.table.height, cfg.gripper.approach_height, cfg.gripper.grasp_height
    v = live.vertices()[k]
    results: list[Any] = [robot.move_to(Pose.from_xyz_yaw(v[0], v[1], z + up)),
                          robot.move_to(Pose.from_xyz_yaw(v[0], v[1], z + down), linear=True)]
    results.append(robot.close_gripper())
    results += [robot.move_to(Pose.from_xyz_yaw(v[0], v[1], z + up), linear=True),
                robot.move_to(Pose.from_xyz_yaw(destination[0], destination[1], z + up)),
                robot.move_to(Pose.from_xyz_yaw(destination[0], destination[1], z + down), linear=True)]
    robot.open_gripper()
    results += [robot.move_to(Pose.from_xyz_yaw(destination[0], destination[1], z + up), linear=True),
                robot.go_home()]
    live.settle(max_time=cfg.settle.max_time)
    return results


# ----------------------------------------------------------------------------- model and rendering
@pytest.mark.parametrize("look", ["plain", "textured", "cluttered"])
def test_model_builds_for_each_appearance(look):
    config = MujocoConfig.model_validate({"scene": _merge(SMALL, {"appearance": {"table": look, "distractors": 5}})})
    built = build_model(config, config.scene, seed=3)
    model = built.model
    assert len(built.vertex_bodies) == 11 and model.nflex == 1
    assert model.opt.timestep == pytest.approx(0.002)
    assert (built.texture is not None) == (look != "plain")
    assert len(built.distractors) == (5 if look == "cluttered" else 0)
    rope_colour = np.array(config.scene.rope.colour)
    for part in built.distractors:
        assert np.linalg.norm(np.array(part.rgba[:3]) - rope_colour) >= 0.35
        assert part.position[2] - config.scene.table.height <= config.scene.rope.radius
    for i in range(len(built.distractors)):
        gid = model.geom(f"distractor_{i}").id
        assert model.geom_contype[gid] == 0 and model.geom_conaffinity[gid] == 0
    table = model.geom("table")
    assert table.pos[2] + table.size[2] == pytest.approx(config.scene.table.height)
    assert table.friction[0] == pytest.approx(config.scene.table.friction)
    sim = MujocoSimulator(config)
    try:
        live = sim.create_scene(seed=3)
        obs = live.reset(seed=0)
        rgb = obs.image().rgb
        assert rgb.shape == (60, 96, 3) and rgb.dtype == np.uint8
        table_px = rgb[~obs.ground_truth.rope_mask]
        if look == "plain":
            assert table_px.std(axis=0).max() < 12
        else:
            assert table_px.std(axis=0).max() > 5
    finally:
        sim.close()


def test_same_scene_seed_same_appearance_other_seed_differs():
    config = MujocoConfig.model_validate({"scene": _merge(SMALL, {"appearance": {"table": "cluttered"}})})
    a, b, c = (build_model(config, config.scene, seed=s) for s in (1, 1, 2))
    assert a.texture is not None and b.texture is not None and c.texture is not None
    assert np.array_equal(a.texture, b.texture) and a.distractors == b.distractors
    assert not np.array_equal(a.texture, c.texture)


def test_camera_projection_matches_the_render():
    # An asymmetric L shape in the +x, +y quadrant: a flipped or shifted camera would miss it.
    shape = np.array([[0.05, 0.05], [0.3, 0.05], [0.3, 0.2]])
    scenario = Scenario(name="L", goal=ShapeGoal(name="L", points=shape), initial=ShapeGoal(name="L", points=shape))
    sim = simulator({"rope": {"length": 0.4}, "camera": {"width": 320, "height": 200}})
    try:
        live = sim.create_scene(seed=0)
        obs = live.reset(seed=0, scenario=scenario)
        camera = obs.image().camera
        assert camera == live.config.camera_model() == live.goal_context().camera
        mask = obs.ground_truth.rope_mask
        pixels = camera.project(obs.ground_truth.rope_vertices)
        hits = [mask[int(v), int(u)] for u, v in pixels]
        assert all(hits), pixels[~np.array(hits)]
        # the mask's pixels straddle the projected centre line: its centroid is the projection's
        rows, cols = np.nonzero(mask)
        assert cols.mean() > camera.width / 2 and rows.mean() < camera.height / 2  # +x right, +y up
        assert live.render_mask().sum() == mask.sum()
    finally:
        sim.close()


def test_observation_hides_the_gripper(scene):
    obs = scene.reset(seed=1)
    robot = scene.robot
    v = scene.vertices()[5]
    scene.data.mocap_pos[scene.rope_model.gripper_mocap] = v + np.array([0.0, 0.0, 0.02])  # over the rope, no step
    again = scene.observe()
    assert np.array_equal(again.image().rgb, obs.image().rgb)
    assert np.array_equal(again.ground_truth.rope_mask, obs.ground_truth.rope_mask)
    home = robot.go_home()
    assert home.success
    u, w = scene.camera.project(robot.end_effector_pose().position[None])[0]
    assert not (0 <= u < scene.camera.width and 0 <= w < scene.camera.height)


# ----------------------------------------------------------------------------- grasping
def test_grasp_attaches_and_release_lets_go(scene):
    scene.reset(seed=2)
    robot = scene.robot
    cfg = scene.config
    k = 4
    v = scene.vertices()[k]
    assert robot.move_to(Pose.from_xyz_yaw(v[0], v[1], cfg.table.height + 0.05)).success
    down = Pose.from_xyz_yaw(v[0], v[1], cfg.table.height + cfg.gripper.grasp_height)
    assert robot.move_to(down, linear=True).success
    grip = robot.close_gripper()
    assert grip.attached == f"rope_{k}"
    assert robot.close_gripper().attached == f"rope_{k}"
    lift = robot.move_to(Pose.from_xyz_yaw(v[0] + 0.02, v[1] + 0.05, cfg.table.height + 0.05), linear=True)
    assert lift.success and lift.trajectory is not None and lift.trajectory.shape[1] == 4
    assert lift.sim_time == pytest.approx((len(lift.trajectory) - 1) * 0.002)
    obs = scene.observe()
    assert obs.ground_truth.extras["attached"] == f"rope_{k}"
    held = scene.vertices()[k]
    assert np.linalg.norm(held - robot.end_effector_pose().position) < 0.01
    robot.open_gripper()
    scene.settle(max_time=1.0)
    assert scene.vertices()[k, 2] < cfg.table.height + 2.5 * cfg.rope.radius
    assert scene.observe().ground_truth.extras["attached"] is None
    assert scene.health().ok


def test_void_grasp_is_reported(scene):
    scene.reset(seed=3)
    x0, x1, y0, y1 = scene.config.workspace()
    corners = np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]]) * 0.95
    gaps = [np.linalg.norm(scene.vertices()[:, :2] - c, axis=1).min() for c in corners]
    spot = corners[int(np.argmax(gaps))]
    assert scene.robot.move_to(Pose.from_xyz_yaw(spot[0], spot[1], 0.008)).success
    grip = scene.robot.close_gripper()
    assert grip.attached is None and "void grasp" in grip.message
    assert scene.robot.attached is None


def test_five_random_pick_and_drops_stay_finite():
    sim = simulator({"rope": {"segments": 20}})
    try:
        live = sim.create_scene(seed=0)
        live.reset(seed=4)
        rng = np.random.default_rng(4)
        lo = np.array(live.config.workspace()[::2]) + 0.08
        hi = np.array(live.config.workspace()[1::2]) - 0.08
        attached = 0
        for _ in range(5):
            k = int(rng.integers(21))
            results = pick_and_drop(live, k, rng.uniform(lo, hi))
            attached += results[2].attached is not None
            moves = [r for r in results if hasattr(r, "success")]
            assert all(r.success for r in moves), [r.message for r in moves]
            vertices = live.vertices()
            assert np.all(np.isfinite(vertices))
            segments = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
            assert np.all(np.abs(segments / live.config.rope.segment_length - 1.0) < 0.1)
            assert live.health().ok, live.health().reason
        assert attached == 5
    finally:
        sim.close()


def test_gripper_kinematics(scene):
    robot = scene.robot
    assert robot.kind == "floating_gripper" and robot.dof == 4
    pose = Pose.from_xyz_yaw(0.1, -0.05, 0.1, yaw=4.0)
    q = robot.inverse_kinematics(pose)
    assert q is not None and q[3] == pytest.approx(4.0 - 2 * math.pi)
    assert np.allclose(robot.forward_kinematics(q).position, pose.position)
    assert robot.inverse_kinematics(Pose.from_xyz_yaw(0.1, 0.0, -0.01)) is None  # below the table
    tilted = Pose(position=np.array([0.0, 0.0, 0.1]), quaternion=np.array([math.cos(0.2), math.sin(0.2), 0.0, 0.0]))
    assert robot.inverse_kinematics(tilted) is None
    assert not robot.is_state_valid(np.array([0.0, 0.0, -0.01, 0.0]))
    assert robot.is_state_valid(robot.joint_positions())
    assert robot.move_to(Pose.from_xyz_yaw(5.0, 0.0, 0.1)).failure == "unreachable"
    path = np.array([[0.0, 0.0, 0.1, 0.0], [0.1, 0.0, 0.1, 0.5], [0.1, 0.1, 0.05, -0.5]])
    done = robot.execute_path(path)
    assert done.success and np.allclose(robot.joint_positions(), path[-1])
    assert robot.execute_path(np.zeros((2, 3))).failure == "invalid_path"


# ----------------------------------------------------------------------------- health, determinism, shapes
def test_health_detects_faults_and_reset_recovers(scene):
    scene.reset(seed=5)
    assert scene.health().ok
    scene.data.qpos[scene.rope_model.vertex_qpos[3, 0]] = np.nan
    health = scene.health()
    assert not health.ok and "NaN" in health.reason
    moved = scene.robot.move_to(Pose.from_xyz_yaw(0.0, 0.0, 0.1))
    assert moved.failure == "simulator_fault" and not moved.success
    assert scene.settle(max_time=0.5) == 0.0
    obs = scene.reset(seed=5)
    assert scene.health().ok and np.all(np.isfinite(obs.ground_truth.rope_vertices))
    scene.data.qpos[scene.rope_model.vertex_qpos[3]] += (0.0, 0.0, 0.2)
    assert "stretched" in scene.health().reason
    scene.reset(seed=5)
    scene.data.qvel[scene.rope_model.vertex_dofs[2, 0]] = 50.0
    assert "m/s" in scene.health().reason
    scene.reset(seed=5)
    assert scene.health().ok


def test_reset_is_deterministic():
    sim = simulator()
    try:
        a, b = sim.create_scene(seed=0), sim.create_scene(seed=0)
        first = a.reset(seed=9).ground_truth.rope_vertices
        assert np.array_equal(first, b.reset(seed=9).ground_truth.rope_vertices)
        assert not np.array_equal(first, a.reset(seed=10).ground_truth.rope_vertices)
        assert np.array_equal(first, a.reset(seed=9).ground_truth.rope_vertices)
        assert np.array_equal(a.observe().images["top"].rgb, b.observe().images["top"].rgb)
    finally:
        sim.close()


def test_random_initial_shapes_lie_inside_the_workspace():
    sim = simulator()
    try:
        live = sim.create_scene(seed=0)
        x0, x1, y0, y1 = live.config.workspace()
        margin = live.config.workspace_margin
        for seed in range(6):
            shape = live.initial_shape(np.random.default_rng(seed), None)
            assert np.all(shape[:, 0] >= x0 + margin - 1e-9) and np.all(shape[:, 0] <= x1 - margin + 1e-9)
            assert np.all(shape[:, 1] >= y0 + margin - 1e-9) and np.all(shape[:, 1] <= y1 - margin + 1e-9)
            segments = np.linalg.norm(np.diff(shape, axis=0), axis=1)
            assert np.allclose(segments, live.config.rope.segment_length)
    finally:
        sim.close()


def test_scenario_initial_shape_is_followed(scene):
    t = np.linspace(0.0, 1.0, 80)
    points = np.column_stack([0.4 * t - 0.2, 0.08 * np.sin(2 * math.pi * t)])
    goal = ShapeGoal(name="wave", points=points)
    obs = scene.reset(seed=0, scenario=Scenario(name="wave", goal=goal, initial=goal))
    vertices = obs.ground_truth.rope_vertices
    gaps = np.linalg.norm(vertices[:, None, :2] - points[None], axis=2).min(axis=1)
    assert gaps.max() < 0.01
    with pytest.raises(InputError):
        scene.reset(seed=0, scenario=Scenario(name="bad", goal=goal, initial=Goal(name="x")))
    off_table = ShapeGoal(name="off", points=points + np.array([1.0, 0.0]))
    with pytest.raises(InputError, match="table top"):
        scene.reset(seed=0, scenario=Scenario(name="off", goal=goal, initial=off_table))


def test_library_initial_shapes_settle_healthy():
    sim = simulator({"initial": "library", "rope": {"segments": 20}})
    try:
        live = sim.create_scene(seed=0)
        for seed in range(4):
            obs = live.reset(seed=seed)
            assert live.health().ok, live.health().reason
            assert obs.ground_truth.rope_mask.any()
    finally:
        sim.close()


def test_crossing_initial_shape_is_stacked_and_stays_healthy(scene):
    loop = make_shape("alpha_loop", rope_length=0.5, n_points=128).points
    goal = ShapeGoal(name="loop", points=loop)
    scene.reset(seed=0, scenario=Scenario(name="loop", goal=goal, initial=goal))
    assert scene.health().ok, scene.health().reason


def test_chain_along_keeps_exact_segment_lengths():
    t = np.linspace(0.0, math.pi, 50)
    arc = np.column_stack([np.cos(t), np.sin(t)]) * 0.1
    chain = chain_along(arc, 12, 0.025)
    assert np.allclose(np.linalg.norm(np.diff(chain, axis=0), axis=1), 0.025)
    assert np.allclose(chain[0], arc[0])


def test_config_and_scene_kind_are_validated():
    with pytest.raises(ValueError, match="grasp_timeconst"):
        MujocoConfig(grasp_timeconst=0.001)
    sim = simulator()
    try:
        with pytest.raises(InputError):
            sim.create_scene(seed=-1)

        class Conveyor(SceneConfig):
            kind: str = "conveyor"

        with pytest.raises(InputError, match="rope_on_table"):
            sim.create_scene(Conveyor(), seed=0)
    finally:
        sim.close()


def test_closed_scene_refuses_work():
    sim = simulator()
    live = sim.create_scene(seed=0)
    live.reset(seed=0)
    sim.close()
    assert live.closed
    live.close()
    with pytest.raises(ManipipeError, match="closed"):
        live.observe()


# ----------------------------------------------------------------------------- the contract suite
CONTRACT_SIMULATOR = MujocoSimulator(CONTRACT_PARAMS)


@pytest.mark.parametrize("check", SIMULATOR_CHECKS, ids=lambda c: c.__name__)
def test_simulator_contract(check):
    check(CONTRACT_SIMULATOR)


class _FlippedScene(MujocoRopeScene):
    """Reports a camera whose image is upside down relative to the render."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        cam = self.config.camera
        self.camera = CameraModel.look_at(eye=(*cam.look_at, self.config.table.height + cam.distance),
                                          target=(*cam.look_at, self.config.table.height), up=(0.0, -1.0, 0.0),
                                          width=cam.width, height=cam.height, fovy_deg=cam.fovy_deg)


class _FlippedSimulator(MujocoSimulator):
    """A broken backend for the kit to catch."""

    def _create_scene(self, config, *, seed):
        return _FlippedScene(self.config.scene, settings=self.config, seed=seed)


def test_the_kit_catches_a_camera_that_does_not_match_the_render():
    broken = _FlippedSimulator(CONTRACT_PARAMS)
    with pytest.raises(ContractViolationError, match="projected rope vertices"):
        check_simulator_projection_matches_mask(broken)
    with pytest.raises(ContractViolationError, match="camera_model"):
        check_simulator_observation(broken)


class _ForgetfulScene(MujocoRopeScene):
    """Restores the positions but not the velocities: a snapshot that does not repeat the run."""

    def restore_state(self, snapshot):
        super().restore_state(snapshot)
        self.data.qvel[:] += 0.05


class _ForgetfulSimulator(MujocoSimulator):
    def _create_scene(self, config, *, seed):
        return _ForgetfulScene(self.config.scene, settings=self.config, seed=seed)


def test_the_kit_catches_a_snapshot_that_does_not_repeat_the_run():
    from manipipe.core.testing.simulator_checks import check_simulator_snapshot_round_trip

    check_simulator_snapshot_round_trip(MujocoSimulator(CONTRACT_PARAMS))
    with pytest.raises(ContractViolationError, match="must repeat the first"):
        check_simulator_snapshot_round_trip(_ForgetfulSimulator(CONTRACT_PARAMS))


def test_registered_in_the_registry():
    from manipipe.registry import get_registry

    entry = get_registry().get("simulator", "mujoco")
    assert entry.available, entry.error
    assert entry.resolve() is MujocoSimulator
    built = get_registry().build("simulator", "mujoco", entry.contract_params)
    assert isinstance(built, MujocoSimulator) and built.config.scene.rope.segments == 10
    built.close()


# ----------------------------------------------------------------------------- GL backend selection
@pytest.fixture
def clean_gl(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    monkeypatch.setattr(rendering, "_selected", None)
    monkeypatch.setattr(rendering, "_probe_results", {})
    monkeypatch.setattr(rendering, "_install_context", lambda backend: None)
    return monkeypatch


def test_auto_backend_falls_back_to_osmesa(clean_gl):
    tried = []

    def probe(backend):
        tried.append(backend)
        return "libEGL.so.1: cannot open shared object file" if backend == "egl" else None

    clean_gl.setattr(rendering, "_probe", probe)
    assert rendering.select_backend("auto") == "osmesa"
    assert tried == ["egl", "osmesa"]
    assert os.environ["MUJOCO_GL"] == "osmesa" and os.environ["PYOPENGL_PLATFORM"] == "osmesa"


def test_existing_mujoco_gl_is_respected(clean_gl):
    clean_gl.setattr(rendering, "_probe", lambda backend: pytest.fail("must not probe"))
    clean_gl.setenv("MUJOCO_GL", "osmesa")
    assert rendering.select_backend("auto") == "osmesa"
    with pytest.raises(ManipipeError, match="make them agree"):
        rendering.select_backend("egl")
    clean_gl.setenv("MUJOCO_GL", "disable")
    with pytest.raises(ManipipeError, match="disables rendering"):
        rendering.select_backend("auto")


def test_no_backend_names_the_packages_to_install(clean_gl):
    clean_gl.setattr(rendering, "_probe", lambda backend: f"no {backend}")
    with pytest.raises(ManipipeError) as info:
        rendering.select_backend("auto")
    message = str(info.value)
    assert "\n" not in message
    assert "apt-get install libegl1 libgl1-mesa-dri" in message and "apt-get install libosmesa6" in message


def test_auto_selection_works_after_mujoco_was_imported_without_mujoco_gl(tmp_path):
    # MuJoCo imported first with MUJOCO_GL unset picks GLFW (needs a display); the backend must still render.
    code = (
        "import mujoco\n"
        "from manipipe.plugins.simulators.mujoco.simulator import MujocoSimulator\n"
        "sim = MujocoSimulator({'scene': {'rope': {'segments': 4}, 'camera': {'width': 32, 'height': 20}}})\n"
        "obs = sim.create_scene(seed=0).reset(seed=0)\n"
        "assert obs.ground_truth.rope_mask.any()\n"
        "import os; print(os.environ['MUJOCO_GL'])\n"
        "sim.close()\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120,
                          check=False, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1] in rendering.CANDIDATES


def test_a_restored_state_repeats_the_run_exactly(scene):
    scene.reset(seed=6)
    snapshot = scene.save_state()
    assert scene.supports_snapshots

    def run() -> np.ndarray:
        results = pick_and_drop(scene, 4, np.array([0.05, 0.05]))
        assert results[2].attached == "rope_4"
        scene.settle(max_time=0.3)
        return scene.vertices()

    first, time_first = run(), float(scene.data.time)
    scene.restore_state(snapshot)
    assert float(scene.data.time) == snapshot.physics[0] and scene.robot.attached is None
    assert np.allclose(run(), first, rtol=0.0, atol=1e-9) and float(scene.data.time) == time_first
    # refusing a snapshot while holding, and restoring after a reset: check_simulator_snapshot_round_trip
