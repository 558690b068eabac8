"""The ``projection`` release rule: s = floor(k m / n + 1/2) onto the A*-oriented target (paper Sec. V-C).

Hand-made scenes on a 160 x 100 overhead image with a 10 x 16 grid (10 x 10 pixel cells). The
camera sits 0.8 m above the table with f = 160 px: on the plane z = 0 a world point (x, y) is seen
at ``u = 80 + 200 x``, ``v = 50 - 200 y``, so image right is world +x and image down is world -y
(an image angle a is a world yaw -a).

The current rope is straight along the centre line of grid row 2 (v = 25), with 16 key points at
u = 5, 15, ..., 155: key point k is the centre of cell (2, k), so grasping cell (2, k) grasps k.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from manipipe.core.camera import CameraModel
from manipipe.core.errors import InputError, InvalidInputError
from manipipe.core.types import CameraImage, GraspTarget, Observation, Percept, ShapeGoal, State
from manipipe.plugins.tasks.rope_reshape.release import PathProjectionRelease
from manipipe.plugins.tasks.rope_reshape.representation import GridPathRepresentation
from manipipe.plugins.tasks.rope_reshape.state import RopeState

W, H = 160, 100
ROWS, COLS = 10, 16
PI = math.pi

CAMERA = CameraModel.look_at(eye=(0.0, 0.0, 0.8), target=(0.0, 0.0, 0.0), width=W, height=H,
                             fovy_deg=2.0 * math.degrees(math.atan(50.0 / 160.0)))

CURRENT = np.column_stack([np.arange(5.0, 156.0, 10.0), np.full(16, 25.0)])


def to_world(px: np.ndarray) -> np.ndarray:
    px = np.asarray(px, dtype=float)
    return np.column_stack([(px[:, 0] - 80.0) / 200.0, (50.0 - px[:, 1]) / 200.0])


def current_mask() -> np.ndarray:
    mask = np.zeros((H, W), dtype=bool)
    mask[24:27, :] = True  # a horizontal band, 30% of every cell of grid row 2
    return mask


def vertical_goal(m: int) -> ShapeGoal:
    """A straight target at u = 85 (grid column 8), given from the bottom (v = 95) to the top (v = 5).

    For a current rope in row 2 its top end (85, 5) is the closer to either current end, so the
    oriented target runs down the image: p*_s = (85, 5 + s * 90 / (m - 1)).
    """
    px = np.column_stack([np.full(m, 85.0), np.linspace(95.0, 5.0, m)])
    return ShapeGoal(name=f"vertical{m}", points=to_world(px), family="test")


def horizontal_goal() -> ShapeGoal:
    """A straight target along row 7 (v = 75), parallel to the current rope, given right to left."""
    px = np.column_stack([np.arange(155.0, 4.0, -10.0), np.full(16, 75.0)])
    return ShapeGoal(name="row7", points=to_world(px), family="test")


def make_state(goal: ShapeGoal, path: np.ndarray = CURRENT, mask: np.ndarray | None = None,
               table_height: float = 0.0) -> tuple[GridPathRepresentation, RopeState]:
    rep = GridPathRepresentation({})
    rgb = np.full((H, W, 3), 200, dtype=np.uint8)
    obs = Observation(images={"top": CameraImage(rgb=rgb, camera=CAMERA)}, table_height=table_height)
    percept = Percept(found=True, mask=current_mask() if mask is None else mask, path=path)
    state = rep.represent(percept, goal=goal, observation=obs)
    assert isinstance(state, RopeState)
    return rep, state


def grasp_cell(rep: GridPathRepresentation, state: RopeState, i: int, j: int) -> GraspTarget:
    return rep.grasp_target(state, i * COLS + j)


# --- the release index --------------------------------------------------------------------------


def test_release_index_equals_grasp_index_when_both_paths_have_as_many_points():
    rep, state = make_state(vertical_goal(16))
    release = PathProjectionRelease({})
    np.testing.assert_allclose(state.target_path[0], (85.0, 5.0), atol=1e-9)  # A* is the top end
    for k in (0, 1, 5, 8, 15):
        grasp = grasp_cell(rep, state, 2, k)
        assert grasp.path_index == k
        out = release.release(state=state, grasp=grasp)
        # n = m: s = floor(k m / n + 1/2) = k (1-based), so the 0-based s is k too
        assert out.path_index == k
        np.testing.assert_allclose(out.pixel, (85.0, 5.0 + 6.0 * k), atol=1e-9)
        np.testing.assert_array_equal(out.pixel, state.target_path[k])
        # the world point is the target's own table-plane point, i.e. the goal's point m - 1 - k
        np.testing.assert_array_equal(out.world[:2], vertical_goal(16).points[15 - k])
        assert out.world[2] == 0.0
        np.testing.assert_allclose(out.world, CAMERA.pixel_to_plane(out.pixel[None, :], plane_z=0.0)[0],
                                   atol=1e-12)


# 1-based s = floor(7 (k + 1) / 16 + 1/2), clamped to [1, 7]; listed 0-based (s - 1):
# k+1 = 1: 0.94 -> 0 -> 1;  2: 1.38 -> 1;  3: 1.81 -> 1;  4: 2.25 -> 2;  5: 2.69 -> 2;  6: 3.13 -> 3;
# 7: 3.56 -> 3;  8: 4.0 -> 4 (exact);  9: 4.44 -> 4;  10: 4.88 -> 4;  11: 5.31 -> 5;  12: 5.75 -> 5;
# 13: 6.19 -> 6;  14: 6.63 -> 6;  15: 7.06 -> 7;  16: 7.5 -> 7
N16_TO_M7 = [0, 0, 0, 1, 1, 2, 2, 3, 3, 3, 4, 4, 5, 5, 6, 6]


@pytest.mark.parametrize("angle", ["line_fit", "path_tangent"])
def test_release_index_follows_the_paper_formula_when_n_differs_from_m(angle):
    table = 0.05
    goal = vertical_goal(7)
    _, state = make_state(goal, path=CURRENT, table_height=table)
    assert len(state.target_path) == 7
    release = PathProjectionRelease({"angle": angle})
    for k in range(16):
        grasp = GraspTarget(action=2 * COLS + k, cell=(2, k), pixel=CURRENT[k].copy(),
                            world=CAMERA.pixel_to_plane(CURRENT[k][None, :], plane_z=table)[0], path_index=k)
        out = release.release(state=state, grasp=grasp)
        s = N16_TO_M7[k]
        assert out.path_index == s, k
        np.testing.assert_array_equal(out.pixel, state.target_path[s])
        # the target's table-plane point (the target is reversed: A* is its last given point)
        np.testing.assert_array_equal(out.world[:2], goal.points[6 - s])
        assert out.world[2] == table
        np.testing.assert_allclose(out.world, CAMERA.pixel_to_plane(out.pixel[None, :], plane_z=table)[0],
                                   atol=1e-12)


# --- the gripper rotation -------------------------------------------------------------------------


def test_perpendicular_target_turns_the_gripper_by_a_quarter_turn_in_path_order():
    release = PathProjectionRelease({})
    # A = (5, 25) -> A* = (85, 5). Grasp k = 8 at (85, 25): the rope runs along +u (world yaw 0);
    # release at p*_8 = (85, 53): the target runs down the image (world yaw -pi/2).
    rep, state = make_state(vertical_goal(16))
    grasp = grasp_cell(rep, state, 2, 8)
    assert grasp.angle == pytest.approx(0.0, abs=1e-12)
    out = release.release(state=state, grasp=grasp)
    assert out.path_index == 8
    np.testing.assert_allclose(out.pixel, (85.0, 53.0), atol=1e-9)
    np.testing.assert_allclose(out.world, (0.025, -0.015, 0.0), atol=1e-12)
    assert out.angle == pytest.approx(-PI / 2, abs=1e-9)
    assert out.rotation == pytest.approx(-PI / 2, abs=1e-9)

    # The other current direction: A = (155, 25), still closest to the top end (72.8 vs 99.0 px),
    # so A* stays (85, 5). The same cell now holds k = 7, the rope runs along -u (yaw pi) and the
    # release p*_7 = (85, 47) needs the opposite quarter turn: -pi/2 - pi = +pi/2 (mod 2 pi).
    rep, state = make_state(vertical_goal(16), path=CURRENT[::-1].copy())
    np.testing.assert_allclose(state.target_path[0], (85.0, 5.0), atol=1e-9)
    grasp = grasp_cell(rep, state, 2, 8)
    assert grasp.path_index == 7
    assert abs(grasp.angle) == pytest.approx(PI, abs=1e-9)
    out = release.release(state=state, grasp=grasp)
    assert out.path_index == 7
    np.testing.assert_allclose(out.pixel, (85.0, 47.0), atol=1e-9)
    np.testing.assert_allclose(out.world, (0.025, 0.015, 0.0), atol=1e-12)
    assert out.angle == pytest.approx(-PI / 2, abs=1e-9)
    assert out.rotation == pytest.approx(PI / 2, abs=1e-9)


@pytest.mark.parametrize("angle", ["line_fit", "path_tangent"])
def test_reversing_the_current_path_swaps_a_star_and_keeps_the_release(angle):
    # Current rope along row 2, target along row 7, both horizontal. Forward, A = (5, 25) and A* =
    # (5, 75); reversed, A = (155, 25) and A* = (155, 75). Either way the key point at u = 45 goes
    # to the target point at u = 45 without turning the gripper.
    release = PathProjectionRelease({"angle": angle})
    results = []
    for path, k, first in ((CURRENT, 4, (5.0, 75.0)), (CURRENT[::-1].copy(), 11, (155.0, 75.0))):
        rep, state = make_state(horizontal_goal(), path=path)
        np.testing.assert_allclose(state.target_path[0], first, atol=1e-9)
        grasp = grasp_cell(rep, state, 2, 4)
        assert grasp.path_index == k
        out = release.release(state=state, grasp=grasp)
        assert out.path_index == k
        np.testing.assert_allclose(out.pixel, (45.0, 75.0), atol=1e-9)
        np.testing.assert_allclose(out.world, (-0.175, -0.125, 0.0), atol=1e-12)
        assert out.rotation == pytest.approx(0.0, abs=1e-9)
        results.append(out)
    assert results[0].angle == pytest.approx(0.0, abs=1e-9)
    assert abs(results[1].angle) == pytest.approx(PI, abs=1e-9)


def test_angle_config_chooses_between_line_fit_and_path_tangent():
    # In the grasp cell (2, 8) (rows 20..29, columns 80..89) the current mask is a 45-degree
    # diagonal (10 px = 10% of the cell) while the key points run straight along +u. The line fit
    # sees the rope at image angle pi/4 (world yaw -pi/4), the tangent at 0.
    mask = current_mask()
    mask[20:30, 80:90] = False
    mask[np.arange(20, 30), np.arange(80, 90)] = True
    rep, state = make_state(vertical_goal(16), mask=mask)
    assert state.current_grid[2, 8] == 1
    grasp = grasp_cell(rep, state, 2, 8)
    assert grasp.path_index == 8

    line_fit = PathProjectionRelease({}).release(state=state, grasp=grasp)
    tangent = PathProjectionRelease({"angle": "path_tangent"}).release(state=state, grasp=grasp)
    for out in (line_fit, tangent):
        assert out.path_index == 8
        np.testing.assert_allclose(out.pixel, (85.0, 53.0), atol=1e-9)
        np.testing.assert_allclose(out.world, (0.025, -0.015, 0.0), atol=1e-12)
        assert out.angle == pytest.approx(-PI / 2, abs=1e-9)
    assert line_fit.rotation == pytest.approx(-PI / 2 - (-PI / 4), abs=1e-9)
    assert tangent.rotation == pytest.approx(-PI / 2, abs=1e-9)


def test_angle_config_rejects_unknown_modes():
    with pytest.raises(InputError, match="angle"):
        PathProjectionRelease({"angle": "compass"})


# --- void grasps and bad input ----------------------------------------------------------------


def test_void_grasp_releases_where_it_grasped_without_turning():
    rep, state = make_state(vertical_goal(16))
    release = PathProjectionRelease({})
    for i, j in ((0, 0), (5, 8), (9, 15)):  # background, target only, background
        assert state.values[i, j] in (0, 1)
        grasp = grasp_cell(rep, state, i, j)
        assert grasp.void is True
        out = release.release(state=state, grasp=grasp)
        np.testing.assert_array_equal(out.pixel, grasp.pixel)
        np.testing.assert_array_equal(out.world, grasp.world)
        assert out.rotation == 0.0
        assert out.angle == grasp.angle


def test_release_needs_a_rope_state():
    grasp = GraspTarget(action=0, cell=(0, 0), pixel=np.zeros(2), world=np.zeros(3), path_index=0)
    with pytest.raises(InvalidInputError, match="RopeState"):
        PathProjectionRelease({}).release(state=State(values=np.zeros((ROWS, COLS), dtype=np.uint8)), grasp=grasp)
