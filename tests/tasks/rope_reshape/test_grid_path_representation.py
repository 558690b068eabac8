"""The ``grid_path`` representation: Eq. 1 state, target orientation, grasp points (paper Sec. V-B to V-E).

Every expectation below is worked out by hand on a 160 x 100 overhead image with a 10 x 16 grid
(10 x 10 pixel cells). The camera sits 0.8 m above the table with f = 160 px, so on the table
plane z = 0 a world point (x, y) is seen at ``u = 80 + 200 x``, ``v = 50 - 200 y`` (1 px = 5 mm).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from manipipe.core.camera import CameraModel
from manipipe.core.errors import InvalidInputError
from manipipe.core.types import CameraImage, Goal, GoalContext, Observation, Percept, ShapeGoal
from manipipe.plugins.tasks.rope_reshape.representation import GridPathRepresentation
from manipipe.plugins.tasks.rope_reshape.state import RopeState
from manipipe.plugins.tasks.rope_reshape.task import RopeReshapeTask

W, H = 160, 100
ROWS, COLS = 10, 16
FOCAL = 160.0
EYE_Z = 0.8
PI = math.pi


def overhead_camera(width: int = W, height: int = H, focal: float = FOCAL) -> CameraModel:
    fovy = 2.0 * math.degrees(math.atan((height / 2.0) / focal))
    return CameraModel.look_at(eye=(0.0, 0.0, EYE_Z), target=(0.0, 0.0, 0.0), width=width, height=height,
                               fovy_deg=fovy)


CAMERA = overhead_camera()


def to_world(px: np.ndarray) -> np.ndarray:
    """Table-plane (z = 0) points seen at pixels ``px``: the inverse of u = 80 + 200 x, v = 50 - 200 y."""
    px = np.asarray(px, dtype=float)
    return np.column_stack([(px[:, 0] - 80.0) / 200.0, (50.0 - px[:, 1]) / 200.0])


def observation(table_height: float = 0.0, *, width: int = W, height: int = H,
                camera: CameraModel = CAMERA) -> Observation:
    rgb = np.full((height, width, 3), 200, dtype=np.uint8)
    return Observation(images={"top": CameraImage(rgb=rgb, camera=camera)}, table_height=table_height)


def row4_goal(*, right_to_left: bool = True, name: str = "row4") -> ShapeGoal:
    """A straight target along the centre line of grid row 4 (v = 45), from u = 155 to u = 5.

    Drawn 0.012 m = 2.4 px wide, it covers exactly rows 44-45 and columns 4..155: every cell of
    row 4 holds at least 12 of its 100 pixels (>= g_Th = 0.1), every other cell none.
    """
    u = np.linspace(155.0, 5.0, 16) if right_to_left else np.linspace(5.0, 155.0, 16)
    return ShapeGoal(name=name, points=to_world(np.column_stack([u, np.full(16, 45.0)])), family="test")


def vertical_band_mask(u0: int, u1: int) -> np.ndarray:
    mask = np.zeros((H, W), dtype=bool)
    mask[:, u0:u1] = True
    return mask


def vertical_path(u: float, *, downwards: bool = True, n: int = 10) -> np.ndarray:
    v = np.linspace(5.0, 95.0, n) if downwards else np.linspace(95.0, 5.0, n)
    return np.column_stack([np.full(n, u), v])


def represent(rep: GridPathRepresentation, percept: Percept, goal: Goal, table_height: float = 0.0) -> RopeState:
    state = rep.represent(percept, goal=goal, observation=observation(table_height))
    assert isinstance(state, RopeState)
    return state


# --- the state (Eq. 1) ------------------------------------------------------------------------


def test_state_is_twice_current_grid_plus_target_grid():
    rep = GridPathRepresentation({})
    # the rope is a band over columns 30..32 (30% of every cell of grid column 3)
    percept = Percept(found=True, mask=vertical_band_mask(30, 33), path=vertical_path(31.5))
    state = represent(rep, percept, row4_goal())

    current = np.zeros((ROWS, COLS), dtype=np.uint8)
    current[:, 3] = 1
    target = np.zeros((ROWS, COLS), dtype=np.uint8)
    target[4, :] = 1
    np.testing.assert_array_equal(state.current_grid, current)
    np.testing.assert_array_equal(state.target_grid, target)

    expected = np.zeros((ROWS, COLS), dtype=np.uint8)
    expected[4, :] = 1  # target only
    expected[:, 3] = 2  # current only
    expected[4, 3] = 3  # overlap
    np.testing.assert_array_equal(state.values, expected)
    np.testing.assert_array_equal(state.values, 2 * current + target)
    assert state.values.shape == (ROWS, COLS)

    # the target mask: pixels within 1.2 px of v = 45 between u = 5 and 155 (round caps)
    target_mask = np.zeros((H, W), dtype=bool)
    target_mask[44:46, 4:156] = True
    np.testing.assert_array_equal(state.target_mask, target_mask)
    np.testing.assert_array_equal(state.current_mask, percept.mask)

    # valid actions are exactly the current cells, row-major
    assert state.valid_actions is not None
    assert state.valid_actions.shape == (ROWS * COLS,)
    np.testing.assert_array_equal(state.valid_actions, current.reshape(-1).astype(bool))
    assert np.flatnonzero(state.valid_actions).tolist() == [i * COLS + 3 for i in range(ROWS)]

    assert state.camera is CAMERA
    assert state.table_height == 0.0
    np.testing.assert_array_equal(state.current_path, percept.path)


def test_grid_size_and_threshold_come_from_the_config():
    # 5 x 8 grid: 20 x 20 px cells. The target (rows 44-45, columns 4..155) fills 40 of the 400
    # pixels (exactly g_Th = 0.1, so set: ">=") of the inner cells of grid row 2, but only 32 of
    # the end cells (columns 0..19 and 140..159); with g_Th = 0.2 no target cell is set any more.
    rep = GridPathRepresentation({"rows": 5, "cols": 8})
    state = represent(rep, Percept(found=False, reason="none"), row4_goal())
    expected = np.zeros((5, 8), dtype=np.uint8)
    expected[2, 1:7] = 1
    np.testing.assert_array_equal(state.target_grid, expected)
    assert rep.action_space.n == 40

    strict = GridPathRepresentation({"rows": 5, "cols": 8, "grid_threshold": 0.2})
    state = represent(strict, Percept(found=False, reason="none"), row4_goal())
    np.testing.assert_array_equal(state.target_grid, np.zeros((5, 8), dtype=np.uint8))


# --- orientation of the target (A* = target end closest to A) ----------------------------------


@pytest.mark.parametrize(
    ("rope_u", "downwards", "reversed_target"),
    [
        # A = (31.5, 5): 48.0 px from (5, 45), 129.8 px from (155, 45) -> A* is the left end
        (31.5, True, True),
        # A = (31.5, 95): 56.6 px from (5, 45), 133.2 px from (155, 45) -> still the left end
        (31.5, False, True),
        # A = (125.5, 5): 49.7 px from (155, 45), 126.9 px from (5, 45) -> A* is the right end
        (125.5, True, False),
    ],
)
def test_target_path_starts_at_the_end_closest_to_a(rope_u, downwards, reversed_target):
    rep = GridPathRepresentation({})
    goal = row4_goal(right_to_left=True)  # given from u = 155 to u = 5
    path = vertical_path(rope_u, downwards=downwards)
    band = int(rope_u) - 1
    percept = Percept(found=True, mask=vertical_band_mask(band, band + 3), path=path)
    state = represent(rep, percept, goal)

    world = goal.points[::-1] if reversed_target else goal.points
    first = (5.0, 45.0) if reversed_target else (155.0, 45.0)
    np.testing.assert_allclose(state.target_path[0], first, atol=1e-9)
    np.testing.assert_allclose(state.target_path, CAMERA.project(np.column_stack([world, np.zeros(16)])),
                               atol=1e-9)
    assert state.target_world is not None
    np.testing.assert_array_equal(state.target_world, world)
    # the end points of the two paths: A* is the target end nearest A
    a = path[0]
    assert np.linalg.norm(state.target_path[0] - a) < np.linalg.norm(state.target_path[-1] - a)
    # the goal itself is not touched
    np.testing.assert_allclose(goal.points[0], to_world(np.array([[155.0, 45.0]]))[0])


def test_not_found_percept_gives_an_empty_current_grid():
    rep = GridPathRepresentation({})
    goal = row4_goal(right_to_left=True)
    state = represent(rep, Percept(found=False, reason="no rope"), goal)
    np.testing.assert_array_equal(state.current_grid, np.zeros((ROWS, COLS), dtype=np.uint8))
    expected = np.zeros((ROWS, COLS), dtype=np.uint8)
    expected[4, :] = 1
    np.testing.assert_array_equal(state.values, expected)
    np.testing.assert_array_equal(state.values, state.target_grid)
    assert state.valid_actions is not None
    assert not state.valid_actions.any()
    assert state.current_path is None
    assert state.current_mask is None
    # without a current path there is no A: the target keeps its own order
    np.testing.assert_allclose(state.target_path[0], (155.0, 45.0), atol=1e-9)
    np.testing.assert_array_equal(state.target_world, goal.points)
    assert state.overlap == 0.0


# --- grasp targets ----------------------------------------------------------------------------


def test_grasp_target_is_the_key_point_in_the_cell_nearest_its_centre():
    table = 0.05
    rep = GridPathRepresentation({})
    # cell (4, 3) spans u in [30, 40), v in [40, 50); its centre is (35, 45). Four key points lie
    # inside it, at 5.657, 4.031, 3.905 and 6.021 px from the centre; (32.0, 47.5) is the nearest.
    path = np.array([
        [31.5, 5.0], [31.5, 15.0], [31.5, 25.0], [31.5, 35.0],
        [31.0, 41.0], [31.5, 43.0], [32.0, 47.5], [31.0, 49.5],
        [31.5, 55.0], [31.5, 65.0], [31.5, 75.0], [31.5, 85.0], [31.5, 95.0],
    ])
    percept = Percept(found=True, mask=vertical_band_mask(30, 33), path=path)
    state = represent(rep, percept, row4_goal(), table_height=table)
    action = 4 * COLS + 3
    grasp = rep.grasp_target(state, action)

    assert grasp.action == action
    assert grasp.cell == (4, 3)
    assert grasp.void is False
    assert grasp.path_index == 6
    np.testing.assert_array_equal(grasp.pixel, [32.0, 47.5])
    # on the plane z = 0.05 (0.75 m from the camera): x = (32 - 80) / 160 * 0.75, y = (50 - 47.5) / 160 * 0.75
    np.testing.assert_allclose(grasp.world, CAMERA.pixel_to_plane(np.array([[32.0, 47.5]]), plane_z=table)[0],
                               atol=1e-12)
    np.testing.assert_allclose(grasp.world, [-0.225, 0.01171875, table], atol=1e-12)
    # the rope runs down the image (towards world -y) in path order: a world yaw of -pi/2
    assert grasp.angle == pytest.approx(-PI / 2, abs=1e-9)


def test_grasp_target_ignores_key_points_outside_the_cell():
    rep = GridPathRepresentation({})
    # (35, 39) and (29.5, 45) are closer to the centre (35, 45) of cell (4, 3) than (30.5, 40.5)
    # (6.0 and 5.5 px against 6.36 px) but lie in cells (3, 3) and (4, 2)
    path = np.array([[35.0, 30.0], [35.0, 39.0], [30.5, 40.5], [29.5, 45.0], [20.0, 45.0]])
    mask = np.zeros((H, W), dtype=bool)
    mask[40:45, 30:35] = True  # 25% of cell (4, 3)
    state = represent(rep, Percept(found=True, mask=mask, path=path), row4_goal())
    assert state.current_grid[4, 3] == 1
    grasp = rep.grasp_target(state, 4 * COLS + 3)
    assert grasp.void is False
    assert grasp.path_index == 2
    np.testing.assert_array_equal(grasp.pixel, [30.5, 40.5])


@pytest.mark.parametrize(("cell", "value"), [((0, 0), 0), ((4, 0), 1), ((9, 15), 0)])
def test_grasp_on_a_cell_without_rope_is_void(cell, value):
    rep = GridPathRepresentation({})
    percept = Percept(found=True, mask=vertical_band_mask(30, 33), path=vertical_path(31.5))
    state = represent(rep, percept, row4_goal())
    i, j = cell
    assert state.values[i, j] == value
    grasp = rep.grasp_target(state, i * COLS + j)
    assert grasp.void is True
    assert grasp.path_index is None
    assert grasp.cell == cell
    centre = (10.0 * j + 5.0, 10.0 * i + 5.0)
    np.testing.assert_array_equal(grasp.pixel, centre)
    np.testing.assert_allclose(grasp.world, CAMERA.pixel_to_plane(np.array([centre]), plane_z=0.0)[0], atol=1e-12)


def test_every_cell_is_void_when_perception_found_nothing():
    rep = GridPathRepresentation({})
    state = represent(rep, Percept(found=False, reason="no rope"), row4_goal())
    for action in (0, 4 * COLS + 3, ROWS * COLS - 1):
        assert rep.grasp_target(state, action).void is True


def test_grasp_target_rejects_actions_outside_the_grid():
    rep = GridPathRepresentation({})
    state = represent(rep, Percept(found=False, reason="no rope"), row4_goal())
    with pytest.raises(InvalidInputError):
        rep.grasp_target(state, ROWS * COLS)


# --- bad input ----------------------------------------------------------------------------------


def test_percept_mask_of_another_size_than_the_image_raises():
    rep = GridPathRepresentation({})
    small = np.zeros((H - 1, W), dtype=bool)
    small[:, 30:33] = True
    with pytest.raises(InvalidInputError, match="mask"):
        rep.represent(Percept(found=True, mask=small, path=vertical_path(31.5)), goal=row4_goal(),
                      observation=observation())


def test_image_of_another_size_than_the_camera_raises():
    rep = GridPathRepresentation({})
    obs = observation(width=W + 2, height=H)  # the camera is still 160 x 100
    with pytest.raises(InvalidInputError, match="162x100"):
        rep.represent(Percept(found=False, reason="none"), goal=row4_goal(), observation=obs)


def test_a_goal_that_is_not_a_shape_goal_raises():
    rep = GridPathRepresentation({})
    with pytest.raises(InvalidInputError, match="ShapeGoal"):
        rep.represent(Percept(found=False, reason="none"), goal=Goal(name="plain"), observation=observation())


# --- the target cache -------------------------------------------------------------------------


def test_the_same_goal_reuses_its_cached_target_view():
    rep = GridPathRepresentation({})
    goal = row4_goal()
    first = rep.target_view(goal, camera=CAMERA, table_height=0.0)
    assert rep.target_view(goal, camera=CAMERA, table_height=0.0) is first
    percept = Percept(found=True, mask=vertical_band_mask(30, 33), path=vertical_path(31.5))
    s1 = represent(rep, percept, goal)
    s2 = represent(rep, percept, goal)
    assert s1.target_grid is first[2]
    assert s2.target_grid is first[2]
    assert s1.target_mask is s2.target_mask
    # another table height is another view of the goal
    assert rep.target_view(goal, camera=CAMERA, table_height=0.05) is not first


def test_distinct_goals_with_the_same_name_get_their_own_target_grid():
    # Names are not unique keys of goals: target_library gives the same names for every seed (only
    # the placement changes), and a target file "straight.json" is named like the library's
    # "straight". Each goal must be rasterised from its own points.
    rep = GridPathRepresentation({})
    row4 = row4_goal(name="shape")
    u = np.linspace(155.0, 5.0, 16)
    row7 = ShapeGoal(name="shape", points=to_world(np.column_stack([u, np.full(16, 75.0)])), family="test")

    represent(rep, Percept(found=False, reason="none"), row4)
    state = represent(rep, Percept(found=False, reason="none"), row7)

    expected = np.zeros((ROWS, COLS), dtype=np.uint8)
    expected[7, :] = 1
    np.testing.assert_array_equal(state.target_grid, expected)
    # the pixel path and the world path of the state describe the same target
    assert state.target_world is not None
    np.testing.assert_allclose(
        state.target_path, CAMERA.project(np.column_stack([state.target_world, np.zeros(16)])), atol=1e-9
    )


def test_library_goals_of_another_seed_get_their_own_target_grid():
    # The task's library names its shapes alike for every seed; only the placements differ.
    task = RopeReshapeTask({"library_size": 3, "n_keypoints": 32})
    ctx = GoalContext(cable_length=0.5, camera=CAMERA, table_height=0.0)
    first = task.goals(context=ctx, rng=np.random.default_rng(0))
    second = task.goals(context=ctx, rng=np.random.default_rng(1))
    assert [g.name for g in first] == [g.name for g in second]

    rep = GridPathRepresentation({})
    for goal in first:
        represent(rep, Percept(found=False, reason="none"), goal)
    for goal in second:
        state = represent(rep, Percept(found=False, reason="none"), goal)
        fresh = represent(GridPathRepresentation({}), Percept(found=False, reason="none"), goal)
        np.testing.assert_array_equal(state.target_grid, fresh.target_grid, err_msg=goal.name)
        np.testing.assert_array_equal(state.target_path, fresh.target_path, err_msg=goal.name)


# --- collected targets (a perceived mask) -----------------------------------------------------


def test_a_collected_target_uses_its_perceived_mask_not_the_drawn_path():
    rep = GridPathRepresentation({})
    mask = vertical_band_mask(30, 40)  # grid column 3, nothing like the row-4 path
    collected = ShapeGoal(name="collected", points=row4_goal().points, family="test", mask=mask)
    state = represent(rep, Percept(found=False, reason="none"), collected)
    expected = np.zeros((ROWS, COLS), dtype=np.uint8)
    expected[:, 3] = 1
    assert np.array_equal(state.target_grid, expected)
    assert np.array_equal(state.target_mask, mask)
    drawn = represent(rep, Percept(found=False, reason="none"), row4_goal())
    assert drawn.target_grid[4].all() and drawn.target_grid.sum() == COLS  # the same points drawn: row 4


def test_a_collected_mask_of_another_camera_size_is_refused():
    rep = GridPathRepresentation({})
    goal = ShapeGoal(name="small", points=row4_goal().points, mask=np.zeros((50, 80), dtype=bool))
    with pytest.raises(InvalidInputError, match=r"target 'small' has a 80x50 mask but the camera is 160x100"):
        represent(rep, Percept(found=False, reason="none"), goal)
