"""Contract checks for simulators that compile scene descriptions with a cable (MuJoCo, PyBullet, ...).

Each check compiles the kit's own small scene (:func:`contract_scene_description`: a 10-segment
cable on a surface under a 64x40 camera, laid in a seeded arc, with a floating gripper; a
simulator instance may carry its own ``contract_scene(seed) -> SceneDescription``, e.g. the same
scene with an arm), drives it only through the :class:`~manipipe.core.interfaces.simulator.Scene`
and :class:`~manipipe.core.interfaces.robot.Robot` interfaces, and closes it again. A check that
cannot apply (a scene without snapshots, no free spot for a void grasp) raises :class:`SkipCheck`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from ..camera import CameraModel
from ..errors import ManipipeError
from ..interfaces import Component, Robot, Scene, Simulator
from ..scenes.cable_layout import chain_along
from ..scenes.description import Belt, CableConfig, CameraConfig, RaySensor, RigidObject, SceneDescription, SettleConfig
from ..types import GoalContext, GripperResult, Observation, Pose, PrimitiveResult, SceneHealth
from .base import Check, ContractViolationError, SkipCheck, _fail, as_role, fresh

__all__ = [
    "SIMULATOR_CHECKS",
    "ContractViolationError",
    "check_simulator_belt_objects_and_ray_sensors",
    "check_simulator_close_twice",
    "check_simulator_go_home_out_of_view",
    "check_simulator_observation",
    "check_simulator_pick_lift_release",
    "check_simulator_projection_matches_mask",
    "check_simulator_reset_deterministic",
    "check_simulator_robot_kinematics",
    "check_simulator_scene_interface",
    "check_simulator_scene_without_cable",
    "check_simulator_settles",
    "check_simulator_snapshot_round_trip",
    "check_simulator_state_export",
    "check_simulator_void_grasp",
    "contract_scene_description",
    "element_scene_description",
]

_SEED = 11
_PROJECTION_HIT_FRACTION = 0.8
_SETTLE_CHECK_TIME = 0.5
_STILL_DISPLACEMENT = 0.01
_IMAGE_TOLERANCE = 2.0
_MASK_TOLERANCE = 0.02
_REPEAT_TOLERANCE = 1e-9




def _arc_layout(description: SceneDescription, rng: np.random.Generator, scenario: object) -> np.ndarray:
    """A seeded gentle arc of the cable, inside the view with a margin (the kit's layout)."""
    del scenario
    cable = description.cable
    assert cable is not None
    x0, x1, y0, y1 = description.workspace()
    margin = 0.04
    s = np.linspace(0.0, cable.length, 8 * cable.segments + 1)
    shape = np.zeros((len(s), 2))
    for _ in range(200):
        heading = float(rng.uniform(-math.pi, math.pi))
        theta = heading + float(rng.uniform(-1.5, 1.5)) / cable.length * s
        steps = np.column_stack([np.cos(theta), np.sin(theta)])[:-1] * np.diff(s)[:, None]
        shape = np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
        low, high = shape.min(axis=0), shape.max(axis=0)
        room = np.array([x1 - x0 - 2 * margin, y1 - y0 - 2 * margin]) - (high - low)
        if np.all(room > 0):
            offset = np.array([x0 + margin, y0 + margin]) - low + rng.uniform(0.0, 1.0, size=2) * room
            return chain_along(shape + offset, cable.segments + 1, cable.segment_length)
    raise ManipipeError(f"the kit cannot lay a {cable.length} m cable inside the view {description.workspace()}")


def contract_scene_description(seed: int = _SEED, *, robot: str = "floating_gripper") -> SceneDescription:
    """The kit's small scene: a 10-segment 0.4 m cable on a plain surface under a 64x40 camera, short settles.

    Args:
        seed: unused by the description itself (nothing in it is random); resets draw the layout.
        robot: ``floating_gripper`` or ``arm`` (the default Panda beside the view).
    """
    del seed
    described = SceneDescription(
        name="contract_scene", cable=CableConfig(segments=10, length=0.4), cable_name="cable",
        camera=CameraConfig(width=64, height=40), settle=SettleConfig(max_time=1.0),
        robot="arm" if robot == "arm" else "floating_gripper")
    return SceneDescription(**{**described.__dict__, "layout": lambda rng, scenario: _arc_layout(described, rng,
                                                                                                  scenario)})


def _description_for(component: Component, seed: int) -> SceneDescription:
    own = getattr(component, "contract_scene", None)
    description = own(seed) if callable(own) else contract_scene_description(seed)
    if not isinstance(description, SceneDescription):
        _fail(component, f"contract_scene() must return a SceneDescription, got {type(description).__name__}")
    return description


@contextmanager
def _scene(component: Component, seed: int = _SEED) -> Iterator[Scene]:
    """A scene of the kit's (or the component's ``contract_scene``) description, closed afterwards."""
    scene = as_role(component, Simulator).create_scene(_description_for(component, seed), seed=seed)
    if not isinstance(scene, Scene):
        _fail(component, f"create_scene() must return a Scene, got {type(scene).__name__}")
    try:
        yield scene
    finally:
        scene.close()


def _config(component: Component, scene: Scene) -> SceneDescription:
    """The scene's description (``scene.config``), with the cable these checks need."""
    config = getattr(scene, "config", None)
    if not isinstance(config, SceneDescription) or config.cable is None:
        _fail(component, "scene.config must be the SceneDescription it was compiled from (with its cable)")
    assert isinstance(config, SceneDescription)
    return config


def _vertices(component: Component, observation: Observation) -> np.ndarray:
    truth = observation.ground_truth
    if truth is None or truth.cable_vertices is None:
        _fail(component, "observe() must give ground_truth.cable_vertices (the (N, 3) cable vertices, in order)")
    assert truth is not None and truth.cable_vertices is not None
    vertices = np.asarray(truth.cable_vertices)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 2 or not np.all(np.isfinite(vertices)):
        _fail(component, f"ground_truth.cable_vertices must be a finite (N >= 2, 3) array, got shape {vertices.shape}")
    return vertices


def _mask(component: Component, observation: Observation) -> np.ndarray:
    truth = observation.ground_truth
    if truth is None or truth.cable_mask is None:
        _fail(component, "observe() must give ground_truth.cable_mask (the segmentation mask of the cable)")
    assert truth is not None and truth.cable_mask is not None
    return np.asarray(truth.cable_mask)


def _result(component: Component, result: object, what: str) -> PrimitiveResult:
    if not isinstance(result, PrimitiveResult):
        _fail(component, f"{what} must return a PrimitiveResult, got {type(result).__name__}")
    assert isinstance(result, PrimitiveResult)
    if not result.success:
        _fail(component, f"{what} failed ({result.failure}: {result.message})")
    if not (math.isfinite(result.sim_time) and result.sim_time >= 0.0):
        _fail(component, f"{what}: sim_time must be a finite number of simulated seconds >= 0, got {result.sim_time}")
    return result


def _move(component: Component, robot: Robot, xyz: np.ndarray, *, linear: bool, what: str) -> PrimitiveResult:
    return _result(component, robot.move_to(Pose.from_xyz_yaw(*(float(c) for c in xyz)), linear=linear), what)


def _healthy(component: Component, scene: Scene, when: str) -> None:
    health = scene.health()
    if not isinstance(health, SceneHealth):
        _fail(component, f"health() must return a SceneHealth, got {type(health).__name__}")
    if not health.ok:
        _fail(component, f"health() is not ok {when}: {health.reason}")


# ---------------------------------------------------------------- checks
def check_simulator_scene_interface(component: Component) -> None:
    """``create_scene`` gives a Scene with a Robot, a usable goal context and a reset that returns an Observation."""
    with _scene(component) as scene:
        if not isinstance(scene.robot, Robot):
            _fail(component, f"scene.robot must be a Robot, got {type(scene.robot).__name__}")
        context = scene.goal_context()
        if not isinstance(context, GoalContext):
            _fail(component, f"goal_context() must return a GoalContext, got {type(context).__name__}")
        if context.cable_length is None or not (math.isfinite(context.cable_length) and context.cable_length > 0):
            _fail(component, f"goal_context().cable_length must be a positive length, got {context.cable_length}")
        ws = context.workspace
        if ws is None or len(ws) != 4 or not all(math.isfinite(v) for v in ws) or not (ws[0] < ws[1] and ws[2] < ws[3]):
            _fail(component, f"goal_context().workspace must be finite (x_min, x_max, y_min, y_max), got {ws}")
        if not isinstance(context.camera, CameraModel):
            _fail(component, "goal_context().camera must be the scene's CameraModel")
        observation = scene.reset(seed=0)
        if not isinstance(observation, Observation):
            _fail(component, f"reset() must return an Observation, got {type(observation).__name__}")


def check_simulator_reset_deterministic(component: Component) -> None:
    """The same reset seed gives identical vertices (in one scene and in a new one); another seed differs."""
    with _scene(component) as scene:
        first = _vertices(component, scene.reset(seed=3))
        other = _vertices(component, scene.reset(seed=4))
        again = _vertices(component, scene.reset(seed=3))
    with _scene(component) as scene:
        fresh_scene = _vertices(component, scene.reset(seed=3))
    if not np.array_equal(first, again):
        _fail(component, "reset(seed=3) twice gave different cable vertices; seed every random draw from the reset "
              f"seed (max difference {np.abs(first - again).max():.3g} m)")
    if not np.array_equal(first, fresh_scene):
        _fail(component, "reset(seed=3) in two scenes gave different cable vertices; keep no state across resets")
    if np.array_equal(first, other):
        _fail(component, "reset(seed=3) and reset(seed=4) gave the same cable; the initial shape must follow the seed")


def check_simulator_observation(component: Component) -> None:
    """``observe`` gives a uint8 RGB frame and a bool cable mask of the camera's size, finite vertices, z* and time."""
    with _scene(component) as scene:
        scene.reset(seed=1)
        observation = scene.observe()
        expected = _config(component, scene).camera_model()
        context = scene.goal_context()
    frame = observation.image()
    camera = frame.camera
    if not isinstance(camera, CameraModel):
        _fail(component, "the image's camera must be a CameraModel")
    h, w = camera.height, camera.width
    if frame.rgb.dtype != np.uint8 or frame.rgb.shape != (h, w, 3):
        _fail(component, f"the RGB frame must be uint8 of shape {(h, w, 3)}, got {frame.rgb.dtype} {frame.rgb.shape}")
    if camera != expected:
        _fail(component, "the image's camera must equal the scene description's camera_model()")
    if context.camera is not None and camera != context.camera:
        _fail(component, "the image's camera must equal goal_context().camera")
    mask = _mask(component, observation)
    if mask.dtype != np.bool_ or mask.shape != (h, w):
        _fail(component, f"ground_truth.cable_mask must be bool of shape {(h, w)}, got {mask.dtype} {mask.shape}")
    if not mask.any():
        _fail(component, "ground_truth.cable_mask has no cable pixels after reset; the cable must lie in view")
    _vertices(component, observation)
    if not math.isclose(observation.table_height, context.table_height):
        _fail(component, f"observation.table_height {observation.table_height} != goal_context().table_height "
              f"{context.table_height}")
    if not (math.isfinite(observation.time) and observation.time >= 0.0):
        _fail(component, f"observation.time must be the simulated time (finite, >= 0), got {observation.time}")


def check_simulator_projection_matches_mask(component: Component) -> None:
    """Most vertices, projected with the image's CameraModel, land on (or next to) cable pixels of the mask."""
    with _scene(component) as scene:
        observation = scene.reset(seed=2)
    camera = observation.image().camera
    mask = _mask(component, observation)
    pixels = camera.project(_vertices(component, observation))
    h, w = mask.shape
    hits = 0
    for u, v in pixels:
        c, r = math.floor(u), math.floor(v)
        window = mask[max(r - 1, 0):min(r + 2, h), max(c - 1, 0):min(c + 2, w)]
        hits += bool(window.any())
    if hits < _PROJECTION_HIT_FRACTION * len(pixels):
        _fail(component, f"only {hits} of {len(pixels)} projected cable vertices fall on mask pixels; the rendered "
              "camera must match the CameraModel (pose, fovy, pixel centres, image rows top-down)")


def check_simulator_settles(component: Component) -> None:
    """After reset the cable is finite, on the table and still-ish; ``settle`` returns the simulated time it took."""
    with _scene(component) as scene:
        observation = scene.reset(seed=5)
        config = _config(component, scene)
        before = _vertices(component, observation)
        took = scene.settle(max_time=_SETTLE_CHECK_TIME)
        if not (isinstance(took, float | int) and 0.0 <= took <= _SETTLE_CHECK_TIME + 1e-6):
            _fail(component, f"settle(max_time={_SETTLE_CHECK_TIME}) must return the seconds stepped, got {took!r}")
        after = _vertices(component, scene.observe())
        _healthy(component, scene, "after reset and settle")
    moved = float(np.linalg.norm(after - before, axis=1).max())
    if moved > _STILL_DISPLACEMENT:
        _fail(component, f"a cable vertex moved {moved:.3g} m in {_SETTLE_CHECK_TIME} s after reset; reset must settle")
    z, cable = config.surface.height, config.cable
    assert cable is not None
    if np.any(after[:, 2] < z - cable.radius) or np.any(after[:, 2] > z + 6.0 * cable.radius):
        _fail(component, f"after reset the cable must lie on the table (z* = {z}); vertex heights "
              f"{after[:, 2].min():.4f}..{after[:, 2].max():.4f}")


def check_simulator_pick_lift_release(component: Component) -> None:
    """Descending on a vertex and closing attaches it; lifting raises it; opening drops it back on the table."""
    with _scene(component) as scene:
        config = _config(component, scene)
        z = config.surface.height
        vertices = _vertices(component, scene.reset(seed=6))
        robot = scene.robot
        k = len(vertices) // 2
        above = np.array([vertices[k, 0], vertices[k, 1], z + config.gripper.approach_height])
        at = np.array([vertices[k, 0], vertices[k, 1], z + config.gripper.grasp_height])
        robot.open_gripper()
        moved = _move(component, robot, above, linear=False, what="move_to(above the vertex)")
        if moved.trajectory is None or moved.trajectory.ndim != 2 or moved.trajectory.shape[1] != robot.dof:
            _fail(component, f"move_to() must report the executed (K, {robot.dof}) trajectory")
        _move(component, robot, at, linear=True, what="move_to(down to the vertex)")
        grip = robot.close_gripper()
        if not isinstance(grip, GripperResult):
            _fail(component, f"close_gripper() must return a GripperResult, got {type(grip).__name__}")
        if grip.attached is None:
            _fail(component, f"closing the gripper on cable vertex {k} caught nothing ({grip.message})")
        again = robot.close_gripper()
        if again.attached != grip.attached:
            _fail(component, f"closing twice must keep holding {grip.attached!r}, got {again.attached!r}")
        _move(component, robot, above, linear=True, what="move_to(lift)")
        lifted = _vertices(component, scene.observe())[k, 2]
        if lifted < z + 0.5 * config.gripper.approach_height:
            _fail(component, f"lifting to {above[2]:.3f} m raised the held vertex only to {lifted:.4f} m")
        robot.open_gripper()
        robot.open_gripper()
        scene.settle(max_time=1.0)
        dropped = _vertices(component, scene.observe())[k, 2]
        assert config.cable is not None
        if dropped > z + 4.0 * config.cable.radius:
            _fail(component, f"after open_gripper() the vertex stays at {dropped:.4f} m; it must fall to the table")
        _result(component, robot.go_home(), "go_home()")
        scene.settle(max_time=0.5)
        _healthy(component, scene, "after a pick, lift and release")


def _pick_and_drop(component: Component, scene: Scene, vertex: np.ndarray) -> np.ndarray:
    """Grasp the cable at ``vertex``, pull it 3 cm aside, let go and settle 0.3 s; the cable's vertices after."""
    config = _config(component, scene)
    z, robot = config.surface.height, scene.robot
    _move(component, robot, np.array([vertex[0], vertex[1], z + config.gripper.grasp_height]),
          linear=False, what="move_to(the vertex)")
    robot.close_gripper()
    _move(component, robot, np.array([vertex[0] + 0.03, vertex[1], z + 0.03]), linear=True, what="move_to(aside)")
    robot.open_gripper()
    scene.settle(max_time=0.3)
    return _vertices(component, scene.observe())


def _refuses_while_holding(component: Component, scene: Scene, vertex: np.ndarray, k: int, method: str) -> None:
    """Grasp the cable at ``vertex``: ``scene.<method>()`` must then raise ManipipeError; the gripper opens after."""
    config = _config(component, scene)
    held = np.array([vertex[0], vertex[1], config.surface.height + config.gripper.grasp_height])
    _move(component, scene.robot, held, linear=False, what="move_to(a vertex)")
    grip = scene.robot.close_gripper()
    if grip.attached is None:
        _fail(component, f"closing the gripper on cable vertex {k} caught nothing ({grip.message})")
    try:
        getattr(scene, method)()
    except ManipipeError:
        pass
    else:
        _fail(component, f"{method}() while the gripper holds the cable must raise ManipipeError")
    scene.robot.open_gripper()


def _plain(value: object) -> bool:
    """Whether ``value`` is plain data: numpy arrays, numbers, strings, None, and lists / dicts of them."""
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    if isinstance(value, list | tuple):
        return all(_plain(v) for v in value)
    return value is None or isinstance(value, np.ndarray | np.generic | bool | int | float | str)


def check_simulator_state_export(component: Component) -> None:
    """A scene that ``supports_state_export`` goes on in another scene from its exported state (else: nothing).

    The export is plain data (what a checkpoint can hold); imported into a second scene of the same
    description, reset to another seed first, a pick and drop repeats the first scene's within a
    nanometre. Exporting while the gripper holds the cable raises ManipipeError.
    """
    with _scene(component) as scene, _scene(component) as other:
        vertices = _vertices(component, scene.reset(seed=8))
        if not scene.supports_state_export:
            raise SkipCheck(f"{type(scene).__name__} does not export its state (supports_state_export is False)")
        k = len(vertices) // 3
        exported = scene.export_state()
        if not _plain(exported):
            _fail(component, "export_state() must return plain data (numpy arrays, numbers, strings, lists, dicts)")
        first = _pick_and_drop(component, scene, vertices[k])
        other.reset(seed=9)
        other.import_state(exported)
        imported = _vertices(component, other.observe())
        if not np.allclose(imported, vertices, rtol=0.0, atol=_REPEAT_TOLERANCE):
            _fail(component, f"import_state() must put the cable where the exported scene had it; it is "
                  f"{float(np.abs(imported - vertices).max()):.3g} m off")
        again = _pick_and_drop(component, other, vertices[k])
        if not np.allclose(again, first, rtol=0.0, atol=_REPEAT_TOLERANCE):
            _fail(component, f"a pick and drop after import_state() must repeat the exporting scene's (within "
                  f"{_REPEAT_TOLERANCE:g} m); it differs by {float(np.abs(again - first).max()):.3g} m")
        _refuses_while_holding(component, other, again[k], k, "export_state")


def check_simulator_snapshot_round_trip(component: Component) -> None:
    """A scene that ``supports_snapshots`` repeats a pick and drop after ``restore_state`` (else: nothing to check).

    Repeats are compared within a nanometre: the engine's floating point may differ in the last bit.
    The snapshot must stay valid after a reset, and ``save_state`` must refuse while the gripper holds
    the cable (a grasp is not part of a snapshot).
    """
    with _scene(component) as scene:
        vertices = _vertices(component, scene.reset(seed=8))
        if not scene.supports_snapshots:
            raise SkipCheck(f"{type(scene).__name__} does not support snapshots (supports_snapshots is False)")
        k = len(vertices) // 3
        snapshot = scene.save_state()

        def pick_and_drop() -> np.ndarray:
            return _pick_and_drop(component, scene, vertices[k])

        first = pick_and_drop()
        scene.restore_state(snapshot)
        if scene.robot.joint_positions().shape != (scene.robot.dof,):
            _fail(component, "after restore_state() the robot must report its joint positions")
        restored = _vertices(component, scene.observe())
        if not np.allclose(restored, vertices, rtol=0.0, atol=_REPEAT_TOLERANCE):
            _fail(component, f"restore_state() must return the cable to the saved state; it is "
                  f"{float(np.abs(restored - vertices).max()):.3g} m off")
        for when in ("after restore_state()", "after a reset and restore_state()"):
            again = pick_and_drop()
            if not np.allclose(again, first, rtol=0.0, atol=_REPEAT_TOLERANCE):
                _fail(component, f"a pick and drop {when} must repeat the first (within {_REPEAT_TOLERANCE:g} m); "
                      f"it differs by {float(np.abs(again - first).max()):.3g} m")
            _refuses_while_holding(component, scene, again[k], k, "save_state")
            scene.reset(seed=9)
            scene.restore_state(snapshot)  # a snapshot stays valid after a reset
        scene.discard_state(snapshot)


def check_simulator_void_grasp(component: Component) -> None:
    """Closing the gripper far from the cable catches nothing (``attached is None``) and says so."""
    with _scene(component) as scene:
        config = _config(component, scene)
        vertices = _vertices(component, scene.reset(seed=7))
        x0, x1, y0, y1 = scene.goal_context().workspace or config.workspace()
        grid = np.stack(np.meshgrid(np.linspace(x0, x1, 9)[1:-1], np.linspace(y0, y1, 9)[1:-1]), axis=-1).reshape(-1, 2)
        gaps = np.linalg.norm(grid[:, None, :] - vertices[None, :, :2], axis=2).min(axis=1)
        spot = grid[int(np.argmax(gaps))]
        if gaps.max() < 3.0 * config.gripper.reach:
            raise SkipCheck(f"no spot in view lies {3.0 * config.gripper.reach:.3f} m from the cable after this reset")
        robot = scene.robot
        _move(component, robot, np.array([*spot, config.surface.height + config.gripper.grasp_height]), linear=False,
              what="move_to(away from the cable)")
        grip = robot.close_gripper()
        if not isinstance(grip, GripperResult):
            _fail(component, f"close_gripper() must return a GripperResult, got {type(grip).__name__}")
        if grip.attached is not None:
            _fail(component, f"closing {gaps.max():.3f} m from the cable attached {grip.attached!r}; it is a void "
                  "grasp")
        if not grip.message:
            _fail(component, "a void grasp must say why in GripperResult.message")
        robot.open_gripper()
        _healthy(component, scene, "after a void grasp")


def check_simulator_go_home_out_of_view(component: Component) -> None:
    """``go_home`` parks the grasp frame outside the image; images taken at home agree before and after a move."""
    with _scene(component) as scene:
        config = _config(component, scene)
        scene.reset(seed=8)
        robot = scene.robot
        _result(component, robot.go_home(), "go_home()")
        scene.settle(max_time=0.5)
        first = scene.observe()
        camera = first.image().camera
        home = np.asarray(robot.end_effector_pose().position, dtype=float)
        cam = camera.camera_from_world
        depth = float((cam[:3, :3] @ home + cam[:3, 3])[2])
        if depth > 0.0:
            u, v = camera.project(home[None, :])[0]
            if 0.0 <= u < camera.width and 0.0 <= v < camera.height:
                _fail(component, f"go_home() leaves the gripper in view (at pixel {u:.1f}, {v:.1f}); park it outside")
        x0, x1, y0, y1 = config.workspace()
        _move(component, robot, np.array([(x0 + x1) / 2, (y0 + y1) / 2, config.surface.height
                                          + 2.0 * config.gripper.approach_height]), linear=False,
              what="move_to(over the table)")
        _result(component, robot.go_home(), "go_home() again")
        second = scene.observe()
    a, b = first.image().rgb.astype(float), second.image().rgb.astype(float)
    if float(np.abs(a - b).mean()) > _IMAGE_TOLERANCE:
        _fail(component, f"two images with the gripper home differ by {np.abs(a - b).mean():.2f} grey levels on "
              "average; the gripper must not show in images taken at home")
    changed = float((_mask(component, first) != _mask(component, second)).mean())
    if changed > _MASK_TOLERANCE:
        _fail(component, f"the cable mask changed on {changed:.1%} of the pixels between two go_home() calls")


def check_simulator_robot_kinematics(component: Component) -> None:
    """Joint limits are ordered, the current state is valid, IK inverts FK above the table and refuses the absurd."""
    with _scene(component) as scene:
        config = _config(component, scene)
        robot = scene.robot
        limits = np.asarray(robot.joint_limits)
        if limits.ndim != 2 or limits.shape[1] != 2 or not np.all(limits[:, 0] < limits[:, 1]):
            _fail(component, f"joint_limits must be a (dof, 2) array of lower < upper bounds, got {limits.tolist()}")
        q = np.asarray(robot.joint_positions(), dtype=float)
        if q.shape != (robot.dof,) or not robot.is_state_valid(q):
            _fail(component, f"joint_positions() {q.tolist()} must be a valid ({robot.dof},) configuration")
        x0, x1, y0, y1 = config.workspace()
        target = Pose.from_xyz_yaw((x0 + x1) / 2, (y0 + y1) / 2, config.surface.height
                                   + config.gripper.approach_height, yaw=0.3)
        solution = robot.inverse_kinematics(target)
        if solution is None:
            _fail(component, "inverse_kinematics() found no configuration above the middle of the table")
        assert solution is not None
        reached = robot.forward_kinematics(solution)
        if float(np.linalg.norm(reached.position - target.position)) > 1e-3:
            _fail(component, f"forward_kinematics(inverse_kinematics(p)) is {reached.position.tolist()}, not "
                  f"{target.position.tolist()}")
        far = Pose.from_xyz_yaw(x1 + 100.0, y1 + 100.0, config.surface.height + 100.0)
        if robot.inverse_kinematics(far) is not None:
            _fail(component, "inverse_kinematics() must return None for a pose 100 m away")
        below = np.array(solution, dtype=float)
        if robot.kind == "floating_gripper":
            below[2] = config.surface.height - 0.05
            if robot.is_state_valid(below):
                _fail(component, "is_state_valid() accepted a floating-gripper configuration below the table top")


def check_simulator_close_twice(component: Component) -> None:
    """Closing a scene twice is harmless, the simulator builds another one after, and closes with one open."""
    simulator = as_role(component, Simulator)
    scene = simulator.create_scene(_description_for(component, _SEED), seed=_SEED)
    scene.reset(seed=0)
    scene.close()
    scene.close()
    with _scene(component) as other:
        other.reset(seed=0)
    clone = fresh(simulator)
    assert isinstance(clone, Simulator)
    live = clone.create_scene(_description_for(component, _SEED), seed=_SEED)
    live.reset(seed=0)
    clone.close()
    clone.close()
    live.close()


_BELT_SPEED = 0.1
_BELT_TOLERANCE = 0.05
"""An object rides the belt within 5 % of its speed."""


def element_scene_description() -> SceneDescription:
    """The kit's scene of the generic elements: no cable, a 0.1 m/s belt, a free box, cylinder and ball, a ray."""
    items = tuple(RigidObject(name=name, kind=kind, size=size, position=(-0.2, y, 0.05), rgba=(0.8, 0.2, 0.2, 1.0),
                              collides=True, mass=0.1)
                  for name, kind, size, y in (("item", "box", (0.025, 0.025, 0.025), 0.0),
                                              ("can", "cylinder", (0.025, 0.025), 0.065),
                                              ("ball", "sphere", (0.025,), -0.065)))
    belt = Belt(name="belt", size=(0.8, 0.2), position=(0.0, 0.0, 0.02), velocity=(_BELT_SPEED, 0.0))
    beam = RaySensor(name="beam", origin=(0.0, -0.2, 0.04), direction=(0.0, 1.0, 0.0), max_range=0.4)
    return SceneDescription(name="contract_elements", camera=CameraConfig(width=64, height=40), objects=items,
                            belts=(belt,), ray_sensors=(beam,), settle=SettleConfig(max_time=0.2))


def check_simulator_scene_without_cable(component: Component) -> None:
    """A description with no cable compiles: reset, observe (no cable in the ground truth), the robot moves."""
    simulator = as_role(component, Simulator)
    scene = simulator.create_scene(SceneDescription(name="contract_bare", camera=CameraConfig(width=32, height=20)),
                                   seed=_SEED)
    try:
        observation = scene.reset(seed=0)
        truth = observation.ground_truth
        if truth is None or truth.cable_vertices is not None or truth.cable_mask is not None:
            _fail(component, "a scene without a cable must report ground_truth with cable_vertices and cable_mask None")
        if scene.goal_context().cable_length is not None:
            _fail(component, "goal_context().cable_length must be None in a scene without a cable")
        x0, x1, y0, y1 = scene.config.workspace()
        _move(component, scene.robot, np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.05]), linear=False,
              what="move_to(over the surface) without a cable")
        grip = scene.robot.close_gripper()
        if grip.attached is not None:
            _fail(component, f"closing the gripper in a scene with nothing to grasp attached {grip.attached!r}")
        _healthy(component, scene, "in a scene without a cable")
    finally:
        scene.close()


def check_simulator_belt_objects_and_ray_sensors(component: Component) -> None:
    """Free objects (box, cylinder, ball) land on a belt and ride it at its speed; a ray across it sees them pass."""
    simulator = as_role(component, Simulator)
    scene = simulator.create_scene(element_scene_description(), seed=_SEED)
    try:
        observation = scene.reset(seed=0)
        if "beam" not in observation.sensors or np.shape(observation.sensors["beam"]) != (1,):
            _fail(component, "observe() must give each ray sensor's reading as sensors[name], shape (1,)")
        if float(observation.sensors["beam"][0]) != -1.0:
            _fail(component, f"a ray with nothing on it must read -1, got {observation.sensors['beam'].tolist()}")
        truth = observation.ground_truth
        names = ("item", "can", "ball")
        if truth is None or any(name not in truth.object_poses for name in names):
            _fail(component, "ground_truth.object_poses must hold every free object's pose")
        assert truth is not None
        start = {name: np.asarray(truth.object_poses[name].position, dtype=float) for name in names}
        readings = []
        for _ in range(30):
            took = scene.advance(0.1)
            if not math.isclose(took, 0.1, rel_tol=0.05, abs_tol=1e-6):
                _fail(component, f"advance(0.1) must step 0.1 simulated seconds, stepped {took}")
            readings.append(float(scene.observe().sensors["beam"][0]))
        final = scene.observe().ground_truth
        assert final is not None
        end = {name: np.asarray(final.object_poses[name].position, dtype=float) for name in names}
        _healthy(component, scene, "with a belt, a free object and a ray sensor")
    finally:
        scene.close()
    for name in names:
        speed = float(end[name][0] - start[name][0]) / 3.0
        if abs(speed - _BELT_SPEED) > _BELT_TOLERANCE * _BELT_SPEED:
            _fail(component, f"the {name} on a {_BELT_SPEED} m/s belt moved at {speed:.4f} m/s (allowed: within "
                  f"{_BELT_TOLERANCE:.0%}; it must ride the belt, not roll or slip)")
        if not (0.04 < end[name][2] < 0.06):
            _fail(component, f"the free {name} (0.025 from its centre to its base) must rest on the belt top "
                  f"(z 0.02): its centre is at {end[name][2]:.4f}")
    seen = [r for r in readings if r >= 0.0]
    if not seen or not all(0.1 < r < 0.3 for r in seen) or readings[-1] != -1.0:
        _fail(component, f"the beam across the belt must see the box pass (about 0.175 m away) and then read -1; "
              f"it read {readings}")


SIMULATOR_CHECKS: tuple[Check, ...] = (
    check_simulator_scene_interface,
    check_simulator_reset_deterministic,
    check_simulator_observation,
    check_simulator_projection_matches_mask,
    check_simulator_settles,
    check_simulator_snapshot_round_trip,
    check_simulator_state_export,
    check_simulator_pick_lift_release,
    check_simulator_void_grasp,
    check_simulator_go_home_out_of_view,
    check_simulator_robot_kinematics,
    check_simulator_close_twice,
    check_simulator_scene_without_cable,
    check_simulator_belt_objects_and_ray_sensors,
)
"""The simulator role's checks, for ``ROLE_CHECKS["simulator"]``."""
