"""The MuJoCo and PyBullet simulator backends: model, camera, grasping, health, determinism and the contract.

Every test that checks the same behaviour on both engines runs once per backend (the module-scoped
``backend`` fixture, parametrized over :data:`BACKENDS`); where the engines differ, in a tolerance or
in how a test reaches into the live physics, the difference is one entry of :data:`PER_BACKEND` or
one small function of :class:`Backend`. Tests that use MuJoCo- or PyBullet-only API run on that
engine alone (:data:`MUJOCO_ONLY`, :data:`PYBULLET_ONLY`; their ids end in ``[mujoco]`` or
``[pybullet]``) and sit in the two engine sections at the end.

Real engines at small sizes (10-segment rope, 96x60 or 64x40 images, short settles): MuJoCo renders
with the backend's own GL auto-selection (EGL, then OSMesa, which sets ``MUJOCO_GL`` itself),
PyBullet with DIRECT clients and TinyRenderer. An engine that is not installed skips its tests only.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from manipipe.core.camera import CameraModel
from manipipe.core.errors import InputError, ManipipeError
from manipipe.core.interfaces.simulator import SceneConfig
from manipipe.core.testing import ContractViolationError
from manipipe.core.testing.simulator_checks import (
    SIMULATOR_CHECKS,
    check_simulator_observation,
    check_simulator_projection_matches_mask,
)
from manipipe.core.types import Goal, Pose, Scenario, ShapeGoal
from manipipe.plugins.tasks.rope_reshape.dlo.targets import make_shape
from manipipe.plugins.tasks.rope_reshape.scene import ROPE_COLOUR_DISTANCE, describe
from manipipe.plugins.tasks.rope_reshape.scene_config import RopeOnTableConfig

BACKENDS = ("mujoco", "pybullet")

SMALL: dict[str, Any] = {
    "rope": {"segments": 10},
    "camera": {"width": 96, "height": 60},
    "appearance": {"texture_size": 32},
    "settle": {"max_time": 1.0},
}

LOOKS = ("plain", "textured", "cluttered")

PER_BACKEND: dict[str, dict[str, Any]] = {
    "mujoco": {
        "timestep": 0.002,
        "table_top_abs": None,  # the table geom's own top: pytest.approx's default tolerance
        "repeat_settle": 0.3,  # a restored run settles 0.3 s more before it is compared ...
        "repeat_atol": 1e-9,  # ... and repeats within 1e-9 m
        "bad_config": {"grasp_timeconst": 0.001},
        "bad_config_match": "grasp_timeconst",
    },
    "pybullet": {
        "timestep": 1.0 / 240.0,
        "table_top_abs": 1e-3,  # the top of the table's AABB
        "repeat_settle": 0.0,  # no extra settle ...
        "repeat_atol": 0.0,  # ... and the restored run repeats bit for bit
        "bad_config": {"solver_iterations": 0},
        "bad_config_match": None,
    },
}
"""What differs per engine in the shared tests: numerics, tolerances and one invalid setting."""


def _merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in extra.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


@dataclass(frozen=True)
class Backend:
    """One simulator plug-in, its :data:`PER_BACKEND` values and the few ways a test reaches into its physics."""

    name: str
    engine: ModuleType
    simulator_class: type[Any]
    scene_class: type[Any]
    config_class: type[Any]
    contract_params: dict[str, object]
    timestep: float
    table_top_abs: float | None
    repeat_settle: float
    repeat_atol: float
    bad_config: dict[str, Any]
    bad_config_match: str | None
    appearance: Callable[[Any], Any]
    """The scene's seeded appearance (``texture``, ``objects``)."""
    table_top: Callable[[Any], float]
    """The height of the table's top in the live physics."""
    hover: Callable[[Any, np.ndarray], None]
    """Put the floating gripper at a position without stepping."""
    displace: Callable[[Any, int, tuple[float, float, float]], None]
    """Move rope element ``i`` (a MuJoCo vertex, a PyBullet capsule) by an offset without stepping."""
    kick: Callable[[Any, int, float], None]
    """Give rope element ``i`` an x velocity (m/s) without stepping."""
    clock: Callable[[Any], float]
    """The scene's simulated time."""
    saved_time: Callable[[Any], float]
    """The simulated time a snapshot holds."""

    def simulator(self, scene: dict[str, Any] | None = None, **params: Any) -> RopeSceneSimulator:
        """The simulator (engine ``params``) on the :data:`SMALL` rope scene, with ``scene`` merged in."""
        return RopeSceneSimulator(self.simulator_class(params), _merge(SMALL, scene or {}))


class RopeSceneSimulator:
    """A real simulator and the rope task's scene params: ``create_scene(seed=s)`` compiles that rope scene.

    The scene is the rope task's (described with the scene seed, as a pipeline does); everything
    else is the simulator's own.
    """

    def __init__(self, simulator: Any, scene: dict[str, Any]) -> None:
        self.simulator = simulator
        self.scene_params = RopeOnTableConfig.model_validate(scene)

    def create_scene(self, description: Any = None, *, seed: int) -> Any:
        """The rope scene described with ``seed`` (or ``description``), compiled by the simulator."""
        if description is None:
            description = describe(self.scene_params, seed=seed) if isinstance(seed, int) and seed >= 0 else \
                describe(self.scene_params, seed=0)
        return self.simulator.create_scene(description, seed=seed)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.simulator, name)


def _mujoco() -> Backend:
    engine = pytest.importorskip("mujoco")
    from manipipe.plugins.simulators.mujoco import CONTRACT_PARAMS, MujocoConfig
    from manipipe.plugins.simulators.mujoco.simulator import MujocoScene, MujocoSimulator

    def table_top(live: Any) -> float:
        table = live.model.geom("table")
        return float(table.pos[2] + table.size[2])

    def hover(live: Any, position: np.ndarray) -> None:
        live.data.mocap_pos[live.cable_model.gripper_mocap] = position

    def displace(live: Any, i: int, offset: tuple[float, float, float]) -> None:
        live.data.qpos[live.cable_model.vertex_qpos[i]] += offset

    def kick(live: Any, i: int, speed: float) -> None:
        live.data.qvel[live.cable_model.vertex_dofs[i, 0]] = speed

    return Backend(name="mujoco", engine=engine, simulator_class=MujocoSimulator, scene_class=MujocoScene,
                   config_class=MujocoConfig, contract_params=CONTRACT_PARAMS, **PER_BACKEND["mujoco"],
                   appearance=lambda live: live.config, table_top=table_top, hover=hover, displace=displace,
                   kick=kick, clock=lambda live: float(live.data.time), saved_time=lambda snap: snap.physics[0])


def _pybullet() -> Backend:
    p = pytest.importorskip("pybullet")
    from manipipe.plugins.simulators.pybullet import CONTRACT_PARAMS, PybulletConfig
    from manipipe.plugins.simulators.pybullet.simulator import PybulletScene, PybulletSimulator

    def table_top(live: Any) -> float:
        _low, high = p.getAABB(live.world.table, -1, physicsClientId=live.client)
        return float(high[2])

    def hover(live: Any, position: np.ndarray) -> None:
        live.robot._set(np.array([*position, 0.0]))

    def displace(live: Any, i: int, offset: tuple[float, float, float]) -> None:
        body = int(live.world.capsules[i])
        position, quat = p.getBasePositionAndOrientation(body, physicsClientId=live.client)
        p.resetBasePositionAndOrientation(body, np.add(position, offset).tolist(), quat, physicsClientId=live.client)
        live.refresh()

    def kick(live: Any, i: int, speed: float) -> None:
        p.resetBaseVelocity(int(live.world.capsules[i]), [speed, 0.0, 0.0], [0.0, 0.0, 0.0],
                            physicsClientId=live.client)
        live.refresh()

    return Backend(name="pybullet", engine=p, simulator_class=PybulletSimulator, scene_class=PybulletScene,
                   config_class=PybulletConfig, contract_params=CONTRACT_PARAMS, **PER_BACKEND["pybullet"],
                   appearance=lambda live: live.config, table_top=table_top, hover=hover,
                   displace=displace, kick=kick, clock=lambda live: live.time, saved_time=lambda snap: snap.time)


_LOADERS: dict[str, Callable[[], Backend]] = {"mujoco": _mujoco, "pybullet": _pybullet}


@pytest.fixture(scope="module", params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> Backend:
    """One simulator backend (skips when its engine is not installed)."""
    return _LOADERS[request.param]()


MUJOCO_ONLY = pytest.mark.parametrize("backend", ["mujoco"], indirect=True)
"""A test of MuJoCo-only API or behaviour."""
PYBULLET_ONLY = pytest.mark.parametrize("backend", ["pybullet"], indirect=True)
"""A test of PyBullet-only API or behaviour."""


@pytest.fixture
def scene(backend: Backend) -> Iterator[Any]:
    sim = backend.simulator()
    live = sim.create_scene(seed=0)
    yield live
    sim.close()


def pick_and_drop(live: Any, k: int, destination: np.ndarray) -> list[Any]:
    """The paper's primitives with the scene's gripper params: approach, descend, grasp, lift, move, lower, release."""
    cfg = live.config
    robot = live.robot
    z, up, down = cfg.surface.height, cfg.gripper.approach_height, cfg.gripper.grasp_height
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


# ============================================================================= both backends
# ----------------------------------------------------------------------------- model and rendering
@pytest.mark.parametrize("look", LOOKS)
def test_scene_builds_for_each_appearance(backend, look):
    sim = backend.simulator({"appearance": {"table": look, "distractors": 5}})
    config = sim.scene_params
    try:
        live = sim.create_scene(seed=3)
        appearance = backend.appearance(live)
        assert (appearance.texture is not None) == (look != "plain")
        assert len(appearance.objects) == (5 if look == "cluttered" else 0)
        rope_colour = np.array(config.rope.colour)
        for part in appearance.objects:
            assert np.linalg.norm(np.array(part.rgba[:3]) - rope_colour) >= ROPE_COLOUR_DISTANCE
            assert part.position[2] - config.table.height <= config.rope.radius
        assert backend.table_top(live) == pytest.approx(config.table.height, abs=backend.table_top_abs)
        obs = live.reset(seed=0)
        rgb = obs.image().rgb
        assert rgb.shape == (60, 96, 3) and rgb.dtype == np.uint8
        table_px = rgb[~obs.ground_truth.cable_mask]
        if look == "plain":
            assert table_px.std(axis=0).max() < 12
        else:
            assert table_px.std(axis=0).max() > 5
    finally:
        sim.close()


def test_the_hard_appearance_masks_the_other_cables_apart_from_the_rope(backend):
    """Other cables (group ``cable``) get their own ground-truth mask from the rope's segmentation render."""
    sim = backend.simulator({"appearance": {"table": "hard", "cables": 3, "distractors": 2},
                             "camera": {"width": 240, "height": 150}})
    try:
        live = sim.create_scene(seed=4)
        obs = live.observe()
    finally:
        sim.close()
    truth = obs.ground_truth
    cables, rope = truth.object_masks["cable"], truth.cable_mask
    assert set(truth.object_masks) == {"cable"}
    assert cables.shape == rope.shape == obs.image().rgb.shape[:2]
    assert rope.any() and cables.any() and not (cables & rope).any()
    scene = describe(sim.scene_params, seed=4)
    parts = [scene.objects[i] for i in scene.object_groups()["cable"]]
    camera = obs.image().camera
    metres_per_px = sim.scene_params.camera.view_extent()[0] / camera.width
    drawn = sum(2.0 * o.size[0] * (2.0 * o.size[1] + 2.0 * o.size[0]) for o in parts) / metres_per_px ** 2
    assert 0.3 * drawn <= cables.sum() <= 1.2 * drawn  # about the cables' footprint, less where they overlap
    centres = camera.project(np.array([o.position for o in parts]))
    inside = [cables[int(v), int(u)] or rope[int(v), int(u)] for u, v in centres
              if 0 <= u < camera.width and 0 <= v < camera.height]
    assert np.mean(inside) > 0.6  # most segment centres show a cable (some lie under the rope or another cable)


def test_a_banded_rope_shows_its_bands_and_its_mask_covers_them(backend):
    red = (0.9, 0.1, 0.1)
    frames = {}
    for pattern in ((), (red,)):
        sim = backend.simulator({"rope": {"segments": 20, "pattern": list(pattern), "pattern_length": 0.05},
                                 "camera": {"width": 160, "height": 100}})
        try:
            obs = sim.create_scene(seed=0).reset(seed=3)
            frames[len(pattern)] = (obs.image().rgb.astype(float), obs.ground_truth.cable_mask)
        finally:
            sim.close()
    (plain, plain_mask), (banded, banded_mask) = frames[0], frames[1]
    reddish = (banded[..., 0] > 150) & (banded[..., 1] < 90)
    assert reddish[banded_mask].mean() > 0.2 and not (plain[..., 0] > 150)[plain_mask & (plain[..., 1] < 90)].any()
    assert (~reddish & banded_mask).mean() > 0.2 * banded_mask.mean()  # the base colour's bands too
    assert not (reddish & ~banded_mask).sum() > 0.05 * reddish.sum()  # the mask covers the bands
    assert abs(int(banded_mask.sum()) - int(plain_mask.sum())) <= 0.1 * plain_mask.sum()


def test_a_tilted_camera_renders_what_its_camera_model_projects(backend):
    """With tilt, the rendered rope and the rope's vertices projected by the observation's camera model agree."""
    sim = backend.simulator({"camera": {"width": 160, "height": 100, "tilt_deg": 12.0, "tilt_azimuth_deg": 30.0}})
    try:
        obs = sim.create_scene(seed=2).reset(seed=2)
    finally:
        sim.close()
    camera, mask = obs.image().camera, obs.ground_truth.cable_mask
    straight = RopeOnTableConfig.model_validate({"camera": {"width": 160, "height": 100}}).camera_model()
    vertices = obs.ground_truth.cable_vertices
    assert np.abs(camera.project(vertices) - straight.project(vertices)).max() > 2.0  # the camera did tilt
    pixels = camera.project(vertices)
    hits = [mask[max(0, int(v) - 1):int(v) + 2, max(0, int(u) - 1):int(u) + 2].any() for u, v in pixels
            if 0 <= u < 160 and 0 <= v < 100]
    assert len(hits) >= 0.8 * len(vertices) and np.mean(hits) > 0.9


def test_same_scene_seed_same_appearance_other_seed_differs(backend):
    sim = backend.simulator({"appearance": {"table": "cluttered"}})
    try:
        a, b, c = (backend.appearance(sim.create_scene(seed=s)) for s in (1, 1, 2))
        assert a.texture is not None and b.texture is not None and c.texture is not None
        assert np.array_equal(a.texture, b.texture) and a.objects == b.objects
        assert not np.array_equal(a.texture, c.texture)
    finally:
        sim.close()


def test_camera_projection_matches_the_render(backend):
    # An asymmetric L shape in the +x, +y quadrant: a flipped or shifted camera would miss it.
    shape = np.array([[0.05, 0.05], [0.3, 0.05], [0.3, 0.2]])
    scenario = Scenario(name="L", goal=ShapeGoal(name="L", points=shape), initial=ShapeGoal(name="L", points=shape))
    sim = backend.simulator({"rope": {"length": 0.4}, "camera": {"width": 320, "height": 200}})
    try:
        live = sim.create_scene(seed=0)
        obs = live.reset(seed=0, scenario=scenario)
        camera = obs.image().camera
        assert camera == live.config.camera_model() == live.goal_context().camera
        mask = obs.ground_truth.cable_mask
        pixels = camera.project(obs.ground_truth.cable_vertices)
        hits = [mask[int(v), int(u)] for u, v in pixels]
        assert all(hits), pixels[~np.array(hits)]
        # the mask's pixels straddle the projected centre line: its centroid is the projection's
        rows, cols = np.nonzero(mask)
        assert cols.mean() > camera.width / 2 and rows.mean() < camera.height / 2  # +x right, +y up
        assert live.render_mask().sum() == mask.sum()
    finally:
        sim.close()


def test_observation_hides_the_gripper(backend, scene):
    obs = scene.reset(seed=1)
    robot = scene.robot
    v = scene.vertices()[5]
    backend.hover(scene, v + np.array([0.0, 0.0, 0.02]))  # over the rope, no step
    again = scene.observe()
    assert np.array_equal(again.image().rgb, obs.image().rgb)
    assert np.array_equal(again.ground_truth.cable_mask, obs.ground_truth.cable_mask)
    home = robot.go_home()
    assert home.success
    u, w = scene.camera.project(robot.end_effector_pose().position[None])[0]
    assert not (0 <= u < scene.camera.width and 0 <= w < scene.camera.height)


# ----------------------------------------------------------------------------- grasping
def test_grasp_attaches_and_release_lets_go(backend, scene):
    scene.reset(seed=2)
    robot = scene.robot
    cfg = scene.config
    k = 4
    v = scene.vertices()[k]
    assert robot.move_to(Pose.from_xyz_yaw(v[0], v[1], cfg.surface.height + 0.05)).success
    down = Pose.from_xyz_yaw(v[0], v[1], cfg.surface.height + cfg.gripper.grasp_height)
    assert robot.move_to(down, linear=True).success
    grip = robot.close_gripper()
    assert grip.attached == f"rope_{k}"
    assert robot.close_gripper().attached == f"rope_{k}"
    lift = robot.move_to(Pose.from_xyz_yaw(v[0] + 0.02, v[1] + 0.05, cfg.surface.height + 0.05), linear=True)
    assert lift.success and lift.trajectory is not None and lift.trajectory.shape[1] == 4
    assert lift.sim_time == pytest.approx((len(lift.trajectory) - 1) * backend.timestep)
    obs = scene.observe()
    assert obs.ground_truth.extras["attached"] == f"rope_{k}"
    held = scene.vertices()[k]
    assert np.linalg.norm(held - robot.end_effector_pose().position) < 0.01
    robot.open_gripper()
    scene.settle(max_time=1.0)
    assert scene.vertices()[k, 2] < cfg.surface.height + 2.5 * cfg.cable.radius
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


def test_five_random_pick_and_drops_stay_finite(backend):
    sim = backend.simulator({"rope": {"segments": 20}})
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
            assert np.all(np.abs(segments / live.config.cable.segment_length - 1.0) < 0.1)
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
def test_health_detects_faults_and_reset_recovers(backend, scene):
    scene.reset(seed=5)
    assert scene.health().ok
    backend.displace(scene, 3, (math.nan, 0.0, 0.0))
    health = scene.health()
    assert not health.ok and "NaN" in health.reason
    moved = scene.robot.move_to(Pose.from_xyz_yaw(0.0, 0.0, 0.1))
    assert moved.failure == "simulator_fault" and not moved.success
    assert scene.settle(max_time=0.5) == 0.0
    obs = scene.reset(seed=5)
    assert scene.health().ok and np.all(np.isfinite(obs.ground_truth.cable_vertices))
    backend.displace(scene, 3, (0.0, 0.0, 0.2))
    assert "stretched" in scene.health().reason
    scene.reset(seed=5)
    backend.kick(scene, 2, 50.0)
    assert "m/s" in scene.health().reason
    scene.reset(seed=5)
    assert scene.health().ok


def test_reset_is_deterministic(backend):
    sim = backend.simulator()
    try:
        a, b = sim.create_scene(seed=0), sim.create_scene(seed=0)
        first = a.reset(seed=9).ground_truth.cable_vertices
        assert np.array_equal(first, b.reset(seed=9).ground_truth.cable_vertices)
        assert not np.array_equal(first, a.reset(seed=10).ground_truth.cable_vertices)
        assert np.array_equal(first, a.reset(seed=9).ground_truth.cable_vertices)
        assert np.array_equal(a.observe().images["top"].rgb, b.observe().images["top"].rgb)
    finally:
        sim.close()


def test_random_initial_shapes_lie_inside_the_workspace(backend):
    sim = backend.simulator()
    try:
        live = sim.create_scene(seed=0)
        x0, x1, y0, y1 = live.config.workspace()
        margin = sim.scene_params.workspace_margin
        for seed in range(6):
            shape = live.initial_shape(np.random.default_rng(seed), None)
            assert np.all(shape[:, 0] >= x0 + margin - 1e-9) and np.all(shape[:, 0] <= x1 - margin + 1e-9)
            assert np.all(shape[:, 1] >= y0 + margin - 1e-9) and np.all(shape[:, 1] <= y1 - margin + 1e-9)
            segments = np.linalg.norm(np.diff(shape, axis=0), axis=1)
            assert np.allclose(segments, live.config.cable.segment_length)
    finally:
        sim.close()


def test_scenario_initial_shape_is_followed(scene):
    t = np.linspace(0.0, 1.0, 80)
    points = np.column_stack([0.4 * t - 0.2, 0.08 * np.sin(2 * math.pi * t)])
    goal = ShapeGoal(name="wave", points=points)
    obs = scene.reset(seed=0, scenario=Scenario(name="wave", goal=goal, initial=goal))
    vertices = obs.ground_truth.cable_vertices
    gaps = np.linalg.norm(vertices[:, None, :2] - points[None], axis=2).min(axis=1)
    assert gaps.max() < 0.01
    with pytest.raises(InputError):
        scene.reset(seed=0, scenario=Scenario(name="bad", goal=goal, initial=Goal(name="x")))
    off_table = ShapeGoal(name="off", points=points + np.array([1.0, 0.0]))
    with pytest.raises(InputError, match="table top"):
        scene.reset(seed=0, scenario=Scenario(name="off", goal=goal, initial=off_table))


def test_library_initial_shapes_settle_healthy(backend):
    sim = backend.simulator({"initial": "library", "rope": {"segments": 20}})
    try:
        live = sim.create_scene(seed=0)
        for seed in range(4):
            obs = live.reset(seed=seed)
            assert live.health().ok, live.health().reason
            assert obs.ground_truth.cable_mask.any()
    finally:
        sim.close()


def test_crossing_initial_shape_is_stacked_and_stays_healthy(scene):
    loop = make_shape("alpha_loop", cable_length=0.5, n_points=128).points
    goal = ShapeGoal(name="loop", points=loop)
    scene.reset(seed=0, scenario=Scenario(name="loop", goal=goal, initial=goal))
    assert scene.health().ok, scene.health().reason


def test_a_restored_state_repeats_the_run_exactly(backend, scene):
    scene.reset(seed=6)
    gripper = scene.robot.joint_positions()
    snapshot = scene.save_state()
    assert scene.supports_snapshots

    def run() -> np.ndarray:
        results = pick_and_drop(scene, 4, np.array([0.05, 0.05]))
        assert results[2].attached == "rope_4"
        if backend.repeat_settle:
            scene.settle(max_time=backend.repeat_settle)
        return scene.vertices()

    first, time_first = run(), backend.clock(scene)
    scene.restore_state(snapshot)
    assert backend.clock(scene) == backend.saved_time(snapshot) and scene.robot.attached is None
    assert np.array_equal(scene.robot.joint_positions(), gripper)
    assert np.allclose(run(), first, rtol=0.0, atol=backend.repeat_atol) and backend.clock(scene) == time_first
    # refusing a snapshot while holding, and restoring after a reset: check_simulator_snapshot_round_trip


def test_an_exported_state_continues_the_run_in_a_new_scene(backend, scene, tmp_path):
    """What a training checkpoint does with a kept scene: export, write, read, import into a fresh engine, go on."""
    from manipipe.core.checkpoints import from_safe, read_checkpoint, to_safe, write_checkpoint
    from manipipe.core.errors import InputError

    scene.reset(seed=6)
    pick_and_drop(scene, 3, np.array([0.04, -0.03]))
    assert scene.supports_state_export
    path = write_checkpoint(tmp_path / "scene.ckpt", {"scene": to_safe(scene.export_state())})
    gripper, clock = scene.robot.joint_positions(), backend.clock(scene)

    def run(live: Any) -> np.ndarray:
        results = pick_and_drop(live, 6, np.array([-0.05, 0.02]))
        assert results[2].attached == "rope_6"
        if backend.repeat_settle:
            live.settle(max_time=backend.repeat_settle)
        return live.vertices()

    first = run(scene)
    other = backend.simulator()
    try:
        fresh = other.create_scene(seed=0)
        fresh.reset(seed=11)  # another world first: the import replaces all of it
        fresh.import_state(from_safe(read_checkpoint(path)["scene"]))
        assert backend.clock(fresh) == clock and np.array_equal(fresh.robot.joint_positions(), gripper)
        assert np.allclose(run(fresh), first, rtol=0.0, atol=backend.repeat_atol)
        foreign = {"engine": "mujoco" if backend.name == "pybullet" else "pybullet"}
        with pytest.raises(InputError, match="scene"):
            fresh.import_state(foreign)
    finally:
        other.close()


# ----------------------------------------------------------------------------- a scene without a cable
def test_a_scene_without_a_cable_compiles_and_runs(backend):
    from manipipe.core.scenes.description import CameraConfig, RigidObject, SceneDescription

    tile = RigidObject(name="tile", kind="box", size=(0.08, 0.08, 0.001), position=(0.1, 0.05, 0.001),
                       quaternion=(1.0, 0.0, 0.0, 0.0), rgba=(0.9, 0.1, 0.1, 1.0))
    description = SceneDescription(name="bare", camera=CameraConfig(width=32, height=20), objects=(tile,))
    sim = backend.simulator_class({})
    try:
        live = sim.create_scene(description, seed=0)
        observation = live.reset(seed=1)
        truth = observation.ground_truth
        assert truth.cable_vertices is None and truth.cable_mask is None
        assert live.goal_context().cable_length is None and live.health().ok
        rgb = observation.image().rgb
        red = (rgb[..., 0].astype(int) - rgb[..., 1]) > 80
        assert rgb.shape == (20, 32, 3) and 4 <= red.sum() < 0.5 * red.size  # the red tile is drawn, in its place
        assert red[:, 16:].sum() > red[:, :16].sum() and red[:10].sum() > red[10:].sum()  # +x right, +y up
        robot = live.robot
        assert robot.move_to(Pose.from_xyz_yaw(0.1, 0.05, 0.05)).success
        assert np.allclose(robot.end_effector_pose().position, [0.1, 0.05, 0.05])
        grip = robot.close_gripper()
        assert grip.attached is None and "void grasp" in grip.message
        assert live.settle(max_time=0.5) >= 0.0 and live.health().ok
    finally:
        sim.close()


def test_the_object_layout_places_free_objects_at_each_reset(backend):
    from manipipe.core.scenes.description import CameraConfig, RigidObject, SceneDescription

    item = RigidObject(name="item", kind="sphere", size=(0.02,), position=(0.0, 0.0, 0.05), collides=True, mass=0.05)

    def layout(rng, scenario):
        return {"item": (np.array([float(rng.uniform(-0.1, 0.1)), 0.05, 0.02]), np.array([1.0, 0.0, 0.0, 0.0]))}

    description = SceneDescription(name="placed", camera=CameraConfig(width=32, height=20), objects=(item,),
                                   object_layout=layout)
    sim = backend.simulator_class({})
    try:
        live = sim.create_scene(description, seed=0)
        first = live.reset(seed=3).ground_truth.object_poses["item"].position
        again = live.reset(seed=3).ground_truth.object_poses["item"].position
        other = live.reset(seed=4).ground_truth.object_poses["item"].position
        expected = np.random.default_rng(3).uniform(-0.1, 0.1)
        assert first[0] == pytest.approx(expected, abs=2e-3) and first[1] == pytest.approx(0.05, abs=2e-3)
        assert first[2] == pytest.approx(0.02, abs=3e-3)  # resting on the table
        assert np.array_equal(first, again) and not np.allclose(first, other)
    finally:
        sim.close()


def test_the_belt_layout_sets_each_resets_belt_speed(backend):
    from manipipe.core.errors import InvalidInputError
    from manipipe.core.scenes.description import Belt, CameraConfig, RigidObject, SceneDescription

    item = RigidObject(name="item", kind="box", size=(0.02, 0.02, 0.02), position=(-0.3, 0.0, 0.05), collides=True,
                       mass=0.1)
    belt = Belt(name="belt", size=(1.0, 0.2), position=(0.0, 0.0, 0.02), velocity=(0.1, 0.0))

    def speeds(rng, scenario):
        return {"belt": (0.05 if scenario is None else 0.15, 0.0)}

    described = SceneDescription(name="speeds", camera=CameraConfig(width=32, height=20), objects=(item,),
                                 belts=(belt,), belt_layout=speeds)
    sim = backend.simulator_class({})
    try:
        live = sim.create_scene(described, seed=0)
        for scenario, expected in ((None, 0.05), (Scenario(name="fast", goal=Goal(name="fast"), seed=1), 0.15)):
            before = live.reset(seed=1, scenario=scenario)
            assert before.ground_truth.extras["belt_velocities"]["belt"] == pytest.approx((expected, 0.0))
            start = before.ground_truth.object_poses["item"].position[0]
            live.advance(0.5)
            middle = live.observe().ground_truth.object_poses["item"].position[0]
            live.advance(2.0)
            end = live.observe().ground_truth.object_poses["item"].position[0]
            assert start < middle and (end - middle) / 2.0 == pytest.approx(expected, rel=0.05)
        wrong = SceneDescription(name="wrong", camera=CameraConfig(width=32, height=20), belts=(belt,),
                                 belt_layout=lambda rng, scenario: {"no_such_belt": (0.1, 0.0)})
        with pytest.raises(InvalidInputError, match="no_such_belt"):
            sim.create_scene(wrong, seed=0).reset(seed=0)
    finally:
        sim.close()


# ----------------------------------------------------------------------------- config, lifecycle
def test_config_and_scene_kind_are_validated(backend):
    config = backend.config_class.model_validate({})
    assert config.timestep == pytest.approx(backend.timestep)
    with pytest.raises(ValueError, match=backend.bad_config_match):
        backend.config_class(**backend.bad_config)
    with pytest.raises(ValueError, match=r"task\.params\.scene"):  # the scene is the task's, not the simulator's
        backend.config_class.model_validate({"scene": {"rope": {"segments": 12}}})
    sim = backend.simulator()
    try:
        with pytest.raises(InputError):
            sim.create_scene(seed=-1)

        class Conveyor(SceneConfig):
            kind: str = "conveyor"

        with pytest.raises(InputError, match="SceneDescription"):
            sim.create_scene(Conveyor(), seed=0)
    finally:
        sim.close()


def test_closed_scene_refuses_work(backend):
    sim = backend.simulator()
    live = sim.create_scene(seed=0)
    live.reset(seed=0)
    sim.close()
    assert live.closed
    live.close()
    with pytest.raises(ManipipeError, match="closed"):
        live.observe()
    with pytest.raises(ManipipeError, match="closed"):
        sim.create_scene(seed=0)


def test_registered_in_the_registry(backend):
    from manipipe.registry import get_registry

    entry = get_registry().get("simulator", backend.name)
    assert entry.available, entry.error
    assert entry.requires == (backend.name,) and entry.extra == backend.name
    assert entry.resolve() is backend.simulator_class
    built = get_registry().build("simulator", backend.name, entry.contract_params)
    assert isinstance(built, backend.simulator_class) and built.config.timestep == pytest.approx(backend.timestep)
    built.close()


# ----------------------------------------------------------------------------- the contract suite
@pytest.fixture(scope="module")
def contract_simulator(backend: Backend) -> Iterator[Any]:
    sim = backend.simulator_class(backend.contract_params)
    yield sim
    sim.close()


@pytest.mark.parametrize("check", SIMULATOR_CHECKS, ids=lambda c: c.__name__)
def test_simulator_contract(contract_simulator, check):
    check(contract_simulator)


def _flipped_camera_simulator(backend: Backend) -> Any:
    """A broken backend for the kit to catch: its scenes report a camera upside down relative to the render."""

    class FlippedScene(backend.scene_class):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            cam = self.config.camera
            self.camera = CameraModel.look_at(eye=(*cam.look_at, self.config.surface.height + cam.distance),
                                              target=(*cam.look_at, self.config.surface.height), up=(0.0, -1.0, 0.0),
                                              width=cam.width, height=cam.height, fovy_deg=cam.fovy_deg)

    class FlippedSimulator(backend.simulator_class):
        def _build_scene(self, description, *, seed):
            return FlippedScene(description, settings=self.config, seed=seed)

    return FlippedSimulator(backend.contract_params)


def test_the_kit_catches_a_camera_that_does_not_match_the_render(backend):
    broken = _flipped_camera_simulator(backend)
    try:
        with pytest.raises(ContractViolationError, match="projected cable vertices"):
            check_simulator_projection_matches_mask(broken)
        with pytest.raises(ContractViolationError, match="camera_model"):
            check_simulator_observation(broken)
    finally:
        broken.close()


# ============================================================================= MuJoCo only
@MUJOCO_ONLY
@pytest.mark.parametrize("look", LOOKS)
def test_mujoco_model_for_each_appearance(backend, look):
    from manipipe.plugins.simulators.mujoco.model import build_model

    config = backend.config_class.model_validate({})
    scene = RopeOnTableConfig.model_validate(_merge(SMALL, {"appearance": {"table": look, "distractors": 5}}))
    built = build_model(config, describe(scene, seed=3))
    model = built.model
    assert len(built.vertex_bodies) == 11 and model.nflex == 1
    assert model.opt.timestep == pytest.approx(backend.timestep)
    assert (built.texture is not None) == (look != "plain")
    assert len(built.objects) == (5 if look == "cluttered" else 0)
    for i in range(len(built.objects)):
        gid = model.geom(f"distractor_{i}").id
        assert model.geom_contype[gid] == 0 and model.geom_conaffinity[gid] == 0
    table = model.geom("table")
    assert table.pos[2] + table.size[2] == pytest.approx(scene.table.height)
    assert table.friction[0] == pytest.approx(scene.table.friction)


@MUJOCO_ONLY
def test_chain_along_keeps_exact_segment_lengths(backend):
    from manipipe.core.scenes.cable_layout import chain_along

    t = np.linspace(0.0, math.pi, 50)
    arc = np.column_stack([np.cos(t), np.sin(t)]) * 0.1
    chain = chain_along(arc, 12, 0.025)
    assert np.allclose(np.linalg.norm(np.diff(chain, axis=0), axis=1), 0.025)
    assert np.allclose(chain[0], arc[0])


@MUJOCO_ONLY
def test_the_kit_catches_a_snapshot_that_does_not_repeat_the_run(backend):
    from manipipe.core.testing.simulator_checks import check_simulator_snapshot_round_trip

    class ForgetfulScene(backend.scene_class):
        """Restores the positions but not the velocities: a snapshot that does not repeat the run."""

        def restore_state(self, snapshot):
            super().restore_state(snapshot)
            self.data.qvel[:] += 0.05

    class ForgetfulSimulator(backend.simulator_class):
        def _build_scene(self, description, *, seed):
            return ForgetfulScene(description, settings=self.config, seed=seed)

    check_simulator_snapshot_round_trip(backend.simulator_class(backend.contract_params))
    with pytest.raises(ContractViolationError, match="must repeat the first"):
        check_simulator_snapshot_round_trip(ForgetfulSimulator(backend.contract_params))


@PYBULLET_ONLY
def test_the_kit_catches_an_import_that_does_not_continue_the_run(backend):
    from manipipe.core.testing.simulator_checks import check_simulator_state_export

    class ForgetfulScene(backend.scene_class):
        """Imports the positions but sets the cable moving: the run does not continue the exported one."""

        def import_state(self, state):
            super().import_state(state)
            for capsule in range(len(self.world.capsules)):
                backend.kick(self, capsule, 0.05)

    class ForgetfulSimulator(backend.simulator_class):
        def _build_scene(self, description, *, seed):
            return ForgetfulScene(description, settings=self.config, seed=seed)

    check_simulator_state_export(backend.simulator_class(backend.contract_params))
    with pytest.raises(ContractViolationError, match="after import_state"):
        check_simulator_state_export(ForgetfulSimulator(backend.contract_params))


# ----------------------------------------------------------------------------- MuJoCo: GL backend selection
@pytest.fixture
def rendering(backend: Backend, monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    """MuJoCo's GL selection with nothing selected, probed or installed yet (``monkeypatch`` undoes it)."""
    from manipipe.plugins.simulators.mujoco import rendering

    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    monkeypatch.setattr(rendering, "_selected", None)
    monkeypatch.setattr(rendering, "_probe_results", {})
    monkeypatch.setattr(rendering, "_install_context", lambda backend: None)
    return rendering


@MUJOCO_ONLY
def test_auto_backend_falls_back_to_osmesa(rendering, monkeypatch):
    tried = []

    def probe(backend):
        tried.append(backend)
        return "libEGL.so.1: cannot open shared object file" if backend == "egl" else None

    monkeypatch.setattr(rendering, "_probe", probe)
    assert rendering.select_backend("auto") == "osmesa"
    assert tried == ["egl", "osmesa"]
    assert os.environ["MUJOCO_GL"] == "osmesa" and os.environ["PYOPENGL_PLATFORM"] == "osmesa"


@MUJOCO_ONLY
def test_existing_mujoco_gl_is_respected(rendering, monkeypatch):
    monkeypatch.setattr(rendering, "_probe", lambda backend: pytest.fail("must not probe"))
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert rendering.select_backend("auto") == "osmesa"
    with pytest.raises(ManipipeError, match="make them agree"):
        rendering.select_backend("egl")
    monkeypatch.setenv("MUJOCO_GL", "disable")
    with pytest.raises(ManipipeError, match="disables rendering"):
        rendering.select_backend("auto")


@MUJOCO_ONLY
def test_no_backend_names_the_packages_to_install(rendering, monkeypatch):
    monkeypatch.setattr(rendering, "_probe", lambda backend: f"no {backend}")
    with pytest.raises(ManipipeError) as info:
        rendering.select_backend("auto")
    message = str(info.value)
    assert "\n" not in message
    assert "apt-get install libegl1 libgl1-mesa-dri" in message and "apt-get install libosmesa6" in message


@MUJOCO_ONLY
def test_auto_selection_works_after_mujoco_was_imported_without_mujoco_gl(backend, tmp_path):
    from manipipe.plugins.simulators.mujoco import rendering

    # MuJoCo imported first with MUJOCO_GL unset picks GLFW (needs a display); the backend must still render.
    code = (
        "import mujoco\n"
        "from manipipe.plugins.simulators.mujoco.simulator import MujocoSimulator\n"
        "from manipipe.plugins.tasks.rope_reshape.scene import build_scene\n"
        "sim = MujocoSimulator({})\n"
        "scene = {'rope': {'segments': 4}, 'camera': {'width': 32, 'height': 20}}\n"
        "obs = build_scene(sim, scene, seed=0).reset(seed=0)\n"
        "assert obs.ground_truth.cable_mask.any()\n"
        "import os; print(os.environ['MUJOCO_GL'])\n"
        "sim.close()\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120,
                          check=False, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1] in rendering.CANDIDATES


# ============================================================================= PyBullet only
# ----------------------------------------------------------------------------- PyBullet: model and rendering
@PYBULLET_ONLY
@pytest.mark.parametrize("look", LOOKS)
def test_pybullet_world_for_each_appearance(backend, look):
    p = backend.engine
    sim = backend.simulator({"appearance": {"table": look, "distractors": 5}})
    try:
        live = sim.create_scene(seed=3)
        world = live.world
        assert len(world.capsules) == 10 and len(world.joints) == 9
        assert (world.texture is not None) == (look != "plain")
        assert len(world.object_bodies) == len(live.config.objects) == (5 if look == "cluttered" else 0)
        for body in world.object_bodies:
            assert p.getCollisionShapeData(body, -1, physicsClientId=live.client) == ()  # visual only
    finally:
        sim.close()


@PYBULLET_ONLY
def test_camera_matrices_are_the_camera_model(backend):
    from manipipe.plugins.simulators.pybullet.rendering import projection_matrix, view_matrix

    p = backend.engine
    sim = backend.simulator({"camera": {"width": 320, "height": 200, "look_at": (0.05, -0.02)}})
    cam = sim.scene_params.camera_model()
    points = np.array([[0.1, 0.05, 0.0], [-0.3, 0.2, 0.0], [0.25, -0.12, 0.03], [0.05, -0.02, 0.1]])
    clip = (projection_matrix(cam, near=0.01, far=3.0, shift=(0.0, 0.0)) @ view_matrix(cam)
            @ np.column_stack([points, np.ones(len(points))]).T).T
    ndc = clip[:, :3] / clip[:, 3:]
    pixels = np.column_stack([(ndc[:, 0] + 1.0) / 2.0 * cam.width, (1.0 - ndc[:, 1]) / 2.0 * cam.height])
    assert np.allclose(pixels, cam.project(points), atol=1e-9)
    # PyBullet's own look-at matrix for the same camera agrees with ours
    reference = p.computeViewMatrix([0.05, -0.02, 0.8], [0.05, -0.02, 0.0], [0.0, 1.0, 0.0])
    assert np.allclose(np.array(reference).reshape(4, 4).T, view_matrix(cam), atol=1e-6)


@PYBULLET_ONLY
def test_rendered_points_land_on_the_camera_model_pixels(backend):
    # Flat discs (3 cm radius) at known world points: their centroids in the segmentation buffer
    # are where CameraModel.project puts the points (TinyRenderer's half-pixel offset is corrected).
    p = backend.engine
    sim = backend.simulator({"camera": {"width": 160, "height": 100}})
    try:
        live = sim.create_scene(seed=0)
        rng = np.random.default_rng(0)
        points = np.column_stack([rng.uniform(-0.3, 0.3, 6), rng.uniform(-0.18, 0.18, 6), np.linspace(0.005, 0.03, 6)])
        bodies = []
        for point in points:
            visual = p.createVisualShape(p.GEOM_CYLINDER, radius=0.03, length=0.001, rgbaColor=[1, 0, 0, 1],
                                         physicsClientId=live.client)
            bodies.append(p.createMultiBody(0.0, -1, visual, basePosition=point.tolist(), physicsClientId=live.client))
        seg = live._renderer.render().segmentation
        expected = live.camera.project(points)
        for body, (u, v) in zip(bodies, expected, strict=True):
            rows, cols = np.nonzero(seg == body)
            assert len(rows) > 10
            assert abs(cols.mean() + 0.5 - u) < 0.3 and abs(rows.mean() + 0.5 - v) < 0.3
    finally:
        sim.close()


@PYBULLET_ONLY
@pytest.mark.parametrize("camera", [{"width": 96, "height": 60}, {"width": 640, "height": 400, "distance": 1.6,
                                                                 "look_at": (0.1, 0.05)}])
def test_a_flat_plain_table_renders_the_same_pixels_as_its_quad(backend, camera):
    # The second camera sees past the table's edges (the view is 1.6 x 1.0 m, the table 1.2 x 0.9 m).
    # (Where the rope is under 2 px wide TinyRenderer sometimes draws the table quad over it; the flat
    # table does not.)
    frames = []
    for flat in (True, False):
        sim = backend.simulator({"camera": camera}, flat_table=flat)
        try:
            live = sim.create_scene(seed=0)
            obs = live.reset(seed=1)
            frames.append((obs.image().rgb, obs.ground_truth.cable_mask, live._renderer.render().segmentation))
        finally:
            sim.close()
    (rgb_a, mask_a, seg_a), (rgb_b, mask_b, seg_b) = frames
    assert np.array_equal(rgb_a, rgb_b) and np.array_equal(mask_a, mask_b) and np.array_equal(seg_a, seg_b)
    assert (seg_a < 0).any() == ("distance" in camera)  # background beyond the table only with the far camera


# ----------------------------------------------------------------------------- PyBullet: grasping, health, resets
@PYBULLET_ONLY
def test_the_last_vertex_can_be_grasped(scene):
    scene.reset(seed=2)
    robot = scene.robot
    v = scene.vertices()[-1]
    assert robot.move_to(Pose.from_xyz_yaw(v[0], v[1], 0.004)).success
    assert robot.close_gripper().attached == "rope_10"
    assert robot.move_to(Pose.from_xyz_yaw(v[0], v[1], 0.05)).success
    assert np.linalg.norm(scene.vertices()[-1] - robot.end_effector_pose().position) < 0.01


@PYBULLET_ONLY
def test_gripper_limits_match_the_mujoco_gripper_logic(scene):
    cfg = scene.config
    limits = scene.robot.joint_limits
    home = scene.world.home
    assert limits[0].tolist() == [-cfg.surface.size_x / 2, cfg.surface.size_x / 2]
    assert limits[1, 1] == pytest.approx(max(cfg.surface.size_y / 2, home[1]))
    assert limits[2].tolist() == pytest.approx([cfg.surface.height, cfg.surface.height + 0.9 * cfg.camera.distance])


@PYBULLET_ONLY
def test_health_detects_a_rope_far_from_the_table_centre(scene):
    scene.reset(seed=5)
    scene.place(scene.vertices() + np.array([3.0, 0.0, 0.0]))
    assert "from the surface centre" in scene.health().reason
    scene.reset(seed=5)
    assert scene.health().ok


@PYBULLET_ONLY
def test_a_reset_forgets_what_ran_before(backend):
    sim = backend.simulator({"appearance": {"table": "textured"}})
    try:
        a, b = sim.create_scene(seed=0), sim.create_scene(seed=0)
        a.reset(seed=1)
        pick_and_drop(a, 5, np.array([0.05, 0.05]))
        v = a.vertices()[3]
        a.robot.move_to(Pose.from_xyz_yaw(v[0], v[1], 0.004))
        assert a.robot.close_gripper().attached is not None  # reset while holding
        texture = a.world.texture
        first = a.reset(seed=9)
        assert a.robot.attached is None and a.world.texture == texture
        second = b.reset(seed=9)
        assert np.array_equal(first.ground_truth.cable_vertices, second.ground_truth.cable_vertices)
        assert np.array_equal(first.image().rgb, second.image().rgb)
        assert np.array_equal(pick_and_drop(a, 4, np.array([0.0, 0.1]))[-1].trajectory,
                              pick_and_drop(b, 4, np.array([0.0, 0.1]))[-1].trajectory)
        assert np.array_equal(a.vertices(), b.vertices())
    finally:
        sim.close()


# ----------------------------------------------------------------------------- PyBullet: the rope model
@PYBULLET_ONLY
def test_capsules_are_laid_without_twist_and_a_rest_shape_feels_no_torque(backend):
    from manipipe.plugins.simulators.pybullet.model import bending_torques, capsule_poses, frames

    t = np.linspace(0.0, math.pi, 12)
    vertices = np.column_stack([0.1 * np.cos(t), 0.1 * np.sin(t), 0.02 * t])  # a helix-like arc
    centres, quats = capsule_poses(vertices)
    axes, directors = frames(quats)
    assert np.allclose(axes, np.diff(vertices, axis=0) / np.linalg.norm(np.diff(vertices, axis=0), axis=1)[:, None])
    assert np.allclose(centres, 0.5 * (vertices[1:] + vertices[:-1]))
    only_twist = bending_torques(axes, directors, np.zeros_like(axes), stiffness=0.0, twist_stiffness=1.0,
                                 damping=0.0)
    assert np.abs(only_twist).max() < 1e-9  # parallel transport: no twist
    straight = np.tile([1.0, 0.0, 0.0], (5, 1))
    up = np.tile([0.0, 0.0, 1.0], (5, 1))
    assert np.abs(bending_torques(straight, up, np.zeros((5, 3)), stiffness=1.0, twist_stiffness=1.0,
                                  damping=0.0)).max() < 1e-12


@PYBULLET_ONLY
def test_bending_torques_straighten_a_bend_and_conserve_angular_momentum(backend):
    from manipipe.plugins.simulators.pybullet.model import bending_torques

    axes = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    directors = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    for tangent, moment in ((False, math.pi / 2), (True, 2.0 * math.tan(math.pi / 4) / math.cos(math.pi / 4) ** 2)):
        torques = bending_torques(axes, directors, np.zeros((2, 3)), stiffness=2.0, twist_stiffness=0.0, damping=0.0,
                                  tangent=tangent)
        assert np.allclose(torques.sum(axis=0), 0.0)
        assert torques[0] == pytest.approx([0.0, 0.0, 2.0 * moment])  # turns capsule 0 towards capsule 1
    twisted = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # directors a quarter turn apart about x
    torques = bending_torques(np.tile([1.0, 0.0, 0.0], (2, 1)), twisted, np.zeros((2, 3)), stiffness=0.0,
                              twist_stiffness=1.0, damping=0.0)
    assert torques[0] == pytest.approx([math.pi / 2, 0.0, 0.0]) and np.allclose(torques.sum(axis=0), 0.0)


@PYBULLET_ONLY
def test_substeps_keep_fine_ropes_stable(backend):
    from manipipe.plugins.simulators.pybullet.model import stable_substeps

    for segments, expected in ((10, 1), (35, 1), (80, 3)):
        config = backend.config_class.model_validate({})
        scene = describe(RopeOnTableConfig.model_validate({"rope": {"segments": segments}}), seed=0)
        assert stable_substeps(config, scene) == expected
    sim = backend.simulator({"rope": {"segments": 60}, "settle": {"max_time": 0.5}})
    try:
        live = sim.create_scene(seed=0)
        assert live.world.substeps == 2
        live.reset(seed=1)
        results = pick_and_drop(live, 30, np.array([0.0, 0.05]))
        assert results[2].attached == "rope_30"
        assert live.health().ok, live.health().reason
        segments = np.linalg.norm(np.diff(live.vertices(), axis=0), axis=1) / live.config.cable.segment_length
        assert np.abs(segments - 1.0).max() < 0.05
    finally:
        sim.close()


# ----------------------------------------------------------------------------- PyBullet: clients, registration
@PYBULLET_ONLY
def test_each_scene_has_its_own_physics_client(backend):
    sim = backend.simulator()
    try:
        a, b = sim.create_scene(seed=0), sim.create_scene(seed=0)
        assert a.client != b.client
        a.reset(seed=1)
        before = b.reset(seed=2).ground_truth.cable_vertices
        a.robot.move_to(Pose.from_xyz_yaw(0.0, 0.0, 0.1))
        a.step(50)
        assert np.array_equal(b.vertices(), before)
    finally:
        sim.close()


@PYBULLET_ONLY
def test_closing_the_simulator_disconnects_its_scenes_clients(backend):
    sim = backend.simulator()
    live = sim.create_scene(seed=0)
    live.reset(seed=0)
    client = live.client
    sim.close()
    assert live.closed
    assert not backend.engine.isConnected(physicsClientId=client)


@PYBULLET_ONLY
def test_registration_module_imports_no_pybullet(backend):
    code = ("import sys\nimport manipipe.plugins.simulators.pybullet as m\n"
            "from manipipe.plugins.simulators.pybullet.config import PybulletConfig\n"
            "PybulletConfig.model_validate({})\n"
            "assert 'pybullet' not in sys.modules, 'pybullet imported'\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
