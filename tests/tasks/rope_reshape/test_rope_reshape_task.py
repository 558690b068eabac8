"""The ``rope_reshape`` task: target library, target files and images, Eq. 3 reward, termination.

Cameras look straight down from 0.8 m. The 32 x 20 camera with a 34-degree vertical field of view
sees the table rectangle |x| <= 0.8 tan(17 deg) * 32 / 20, |y| <= 0.8 tan(17 deg).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from manipipe.core.camera import CameraModel
from manipipe.core.errors import InvalidInputError
from manipipe.core.types import GoalContext, ShapeGoal, State
from manipipe.plugins.perception.threshold.segmenter import ThresholdPerception
from manipipe.plugins.tasks.rope_reshape.dlo import path_length, resample_path
from manipipe.plugins.tasks.rope_reshape.task import RopeReshapeTask, camera_workspace

ROPE = 0.5


def overhead(width: int, height: int, fovy_deg: float = 34.0) -> CameraModel:
    return CameraModel.look_at(eye=(0.0, 0.0, 0.8), target=(0.0, 0.0, 0.0), width=width, height=height,
                               fovy_deg=fovy_deg)


SMALL = overhead(32, 20)
BIG = overhead(320, 200)


def context(camera: CameraModel = SMALL, **kwargs) -> GoalContext:
    return GoalContext(cable_length=ROPE, camera=camera, table_height=0.0, **kwargs)


def shape_goals(task: RopeReshapeTask, ctx: GoalContext, seed: int) -> list[ShapeGoal]:
    goals = task.goals(context=ctx, rng=np.random.default_rng(seed))
    assert all(isinstance(g, ShapeGoal) for g in goals)
    return [g for g in goals if isinstance(g, ShapeGoal)]


# --- the camera's workspace and the target library ---------------------------------------------


def test_camera_workspace_of_an_overhead_camera():
    half_h = 0.8 * math.tan(math.radians(17.0))
    half_w = half_h * 32 / 20
    assert camera_workspace(SMALL, plane_z=0.0) == pytest.approx((-half_w, half_w, -half_h, half_h), abs=1e-12)
    # a table 0.1 m higher is 0.7 m from the camera
    assert camera_workspace(SMALL, plane_z=0.1) == pytest.approx(
        tuple(v * 0.7 / 0.8 for v in (-half_w, half_w, -half_h, half_h)), abs=1e-12
    )


@pytest.mark.parametrize(("library_size", "n_keypoints"), [(30, 64), (7, 16)])
def test_library_goals_have_the_rope_length_and_lie_inside_the_view(library_size, n_keypoints):
    margin = 0.02
    task = RopeReshapeTask({"library_size": library_size, "n_keypoints": n_keypoints, "workspace_margin": margin})
    goals = shape_goals(task, context(), seed=3)
    assert len(goals) == library_size
    assert len({g.name for g in goals}) == library_size
    x_min, x_max, y_min, y_max = camera_workspace(SMALL, plane_z=0.0)
    for goal in goals:
        assert goal.points.shape == (n_keypoints, 2)
        assert path_length(goal.points) == pytest.approx(ROPE, rel=1e-6)
        assert goal.points[:, 0].min() >= x_min + margin - 1e-12, goal.name
        assert goal.points[:, 0].max() <= x_max - margin + 1e-12, goal.name
        assert goal.points[:, 1].min() >= y_min + margin - 1e-12, goal.name
        assert goal.points[:, 1].max() <= y_max - margin + 1e-12, goal.name


def test_an_explicit_workspace_is_used_instead_of_the_camera_view():
    task = RopeReshapeTask({"library_size": 5, "n_keypoints": 16, "workspace_margin": 0.0})
    workspace = (1.0, 1.6, 2.0, 2.6)
    for goal in shape_goals(task, context(workspace=workspace), seed=0):
        assert goal.points[:, 0].min() >= 1.0 - 1e-12
        assert goal.points[:, 0].max() <= 1.6 + 1e-12
        assert goal.points[:, 1].min() >= 2.0 - 1e-12
        assert goal.points[:, 1].max() <= 2.6 + 1e-12


def test_the_same_seed_gives_the_same_goals_and_another_seed_other_placements():
    task = RopeReshapeTask({"library_size": 10, "n_keypoints": 32})
    a = shape_goals(task, context(), seed=11)
    b = shape_goals(task, context(), seed=11)
    c = shape_goals(task, context(), seed=12)
    assert [g.name for g in a] == [g.name for g in b] == [g.name for g in c]
    for ga, gb in zip(a, b, strict=True):
        np.testing.assert_array_equal(ga.points, gb.points)
        assert ga.family == gb.family
    moved = [not np.allclose(ga.points, gc.points) for ga, gc in zip(a, c, strict=True)]
    assert all(moved)
    # only the pose changes: every shape keeps its length
    for gc in c:
        assert path_length(gc.points) == pytest.approx(ROPE, rel=1e-6)


def test_goals_need_the_rope_length():
    task = RopeReshapeTask({"library_size": 3})
    with pytest.raises(InvalidInputError, match="rope"):
        task.goals(context=GoalContext(camera=SMALL), rng=np.random.default_rng(0))


def test_no_library_and_no_targets_is_no_goal():
    with pytest.raises(InvalidInputError, match="no goals"):
        RopeReshapeTask({"library_size": 0}).goals(context=context(), rng=np.random.default_rng(0))


# --- target files -------------------------------------------------------------------------------


def test_target_files_in_json_and_npy_are_loaded(tmp_path):
    l_shape = [[0.0, 0.0], [0.25, 0.0], [0.25, 0.25]]
    named = tmp_path / "corner.json"
    named.write_text(json.dumps({"name": "my_corner", "points": l_shape}))
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps(l_shape))
    array = tmp_path / "line.npy"
    np.save(array, np.array([[-0.25, 0.1], [0.25, 0.1]]))
    task = RopeReshapeTask({"library_size": 2, "n_keypoints": 5,
                            "target_files": [str(named), str(bare), str(array)]})
    goals = shape_goals(task, context(), seed=0)
    assert len(goals) == 5  # the library first, then the files in order
    corner, plain, line = goals[2:]
    assert (corner.name, corner.family) == ("my_corner", "file")
    assert (plain.name, plain.family) == ("bare", "file")
    assert (line.name, line.family) == ("line", "file")
    # resampled to 5 points at uniform arc length (0.125 m apart)
    expected_l = [[0.0, 0.0], [0.125, 0.0], [0.25, 0.0], [0.25, 0.125], [0.25, 0.25]]
    np.testing.assert_allclose(corner.points, expected_l, atol=1e-12)
    np.testing.assert_allclose(plain.points, expected_l, atol=1e-12)
    np.testing.assert_allclose(line.points, [[-0.25, 0.1], [-0.125, 0.1], [0.0, 0.1], [0.125, 0.1], [0.25, 0.1]],
                               atol=1e-12)
    np.testing.assert_allclose(line.points, resample_path(np.load(array), 5), atol=0)


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("broken.json", b"{points: oops"),
        ("short.json", json.dumps([[0.0, 0.0], [0.1, 0.0]]).encode()),  # 0.1 m, the rope is 0.5 m
        ("fake.npy", b"not a numpy file"),
    ],
)
def test_a_broken_target_file_raises_naming_the_file(tmp_path, name, content):
    good = tmp_path / "good.json"
    good.write_text(json.dumps([[0.0, 0.0], [0.5, 0.0]]))
    bad = tmp_path / name
    bad.write_bytes(content)
    task = RopeReshapeTask({"library_size": 0, "target_files": [str(good), str(bad)]})
    with pytest.raises(InvalidInputError) as info:
        task.goals(context=context(), rng=np.random.default_rng(0))
    assert str(info.value).startswith(f"{bad}: ")


# --- target images ------------------------------------------------------------------------------

# An L-shaped rope of exactly 0.5 m on the table: 0.25 m down world -y, then 0.25 m along +x.
L_PATH = np.array([[-0.25, 0.15], [-0.25, -0.10], [0.0, -0.10]])


def draw_rope(path_world: np.ndarray, camera: CameraModel = BIG, thickness: int = 4) -> np.ndarray:
    """A light table with a dark rope drawn along the table-plane path, as a BGR image."""
    px = camera.project(np.column_stack([path_world, np.zeros(len(path_world))]))
    img = np.full((camera.height, camera.width, 3), 220, dtype=np.uint8)
    shift = 4  # sub-pixel vertices; OpenCV puts pixel (c, r) at (c, r), manipipe at (c + 0.5, r + 0.5)
    pts = np.round((px - 0.5) * (1 << shift)).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(img, [pts], isClosed=False, color=(30, 30, 30), thickness=thickness, lineType=cv2.LINE_8,
                  shift=shift)
    return img


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    a, b = polyline[:-1], polyline[1:]
    d = b - a
    t = np.clip(((points[:, None, :] - a) * d).sum(-1) / (d * d).sum(-1), 0.0, 1.0)
    nearest = a + t[..., None] * d
    return np.linalg.norm(points[:, None, :] - nearest, axis=-1).min(axis=1)


def image_task(*files: Path, n_keypoints: int = 64) -> RopeReshapeTask:
    return RopeReshapeTask({"library_size": 0, "n_keypoints": n_keypoints,
                            "target_images": [str(f) for f in files]})


def image_context() -> GoalContext:
    return context(BIG, perception=ThresholdPerception({}))


def test_a_target_image_gives_the_drawn_shape_at_the_rope_length(tmp_path):
    assert path_length(L_PATH) == pytest.approx(ROPE, abs=1e-12)
    file = tmp_path / "l_target.png"
    assert cv2.imwrite(str(file), draw_rope(L_PATH))
    goals = shape_goals(image_task(file), image_context(), seed=0)
    assert len(goals) == 1
    goal = goals[0]
    assert (goal.name, goal.family) == ("l_target", "image")
    assert goal.points.shape == (64, 2)
    assert path_length(goal.points) == pytest.approx(ROPE, rel=1e-9)
    assert distance_to_polyline(goal.points, L_PATH).max() < 0.01
    # its ends are the drawn ends, in either order
    ends = np.array([goal.points[0], goal.points[-1]])
    forward = np.linalg.norm(ends - L_PATH[[0, -1]], axis=1).max()
    backward = np.linalg.norm(ends - L_PATH[[-1, 0]], axis=1).max()
    assert min(forward, backward) < 0.01


def test_a_target_image_needs_a_perception_component(tmp_path):
    file = tmp_path / "l_target.png"
    assert cv2.imwrite(str(file), draw_rope(L_PATH))
    with pytest.raises(InvalidInputError, match="perception"):
        image_task(file).goals(context=context(BIG), rng=np.random.default_rng(0))


def test_a_missing_target_image_raises_naming_the_file(tmp_path):
    missing = tmp_path / "nowhere.png"
    with pytest.raises(InvalidInputError, match=re.escape(str(missing))):
        image_task(missing).goals(context=image_context(), rng=np.random.default_rng(0))


def test_a_target_image_of_the_wrong_size_raises_naming_the_file(tmp_path):
    file = tmp_path / "small.png"
    assert cv2.imwrite(str(file), draw_rope(L_PATH, camera=overhead(160, 100), thickness=2))
    with pytest.raises(InvalidInputError, match=re.escape(str(file))) as info:
        image_task(file).goals(context=image_context(), rng=np.random.default_rng(0))
    assert "160x100" in str(info.value)
    assert "320x200" in str(info.value)


def test_a_blank_target_image_raises_naming_the_file(tmp_path):
    file = tmp_path / "blank.png"
    assert cv2.imwrite(str(file), np.full((200, 320, 3), 220, dtype=np.uint8))
    with pytest.raises(InvalidInputError, match=re.escape(str(file))):
        image_task(file).goals(context=image_context(), rng=np.random.default_rng(0))


def test_an_unreadable_target_image_raises_naming_the_file(tmp_path):
    file = tmp_path / "junk.png"
    file.write_bytes(b"this is no PNG")
    with pytest.raises(InvalidInputError, match=re.escape(str(file))):
        image_task(file).goals(context=image_context(), rng=np.random.default_rng(0))


# --- reward (Eq. 3), success and truncation --------------------------------------------------------


def grid(*rows: list[int]) -> State:
    return State(values=np.array(rows, dtype=np.uint8))


def test_reward_is_eq3_on_an_overlap_gain():
    task = RopeReshapeTask({})
    # rho = 2/4 -> 3/4: r = 10 (1 + 0.25 / 0.5) = 15
    before = grid([3, 3, 2, 1], [0, 0, 0, 0])
    after = grid([3, 3, 3, 1], [0, 0, 0, 0])
    assert task.reward(state=before, action=2, next_state=after) == 15.0
    # grasping an overlapped cell is valid too
    assert task.reward(state=before, action=0, next_state=after) == 15.0
    # rho = 0 -> 1: r = 10 (1 + 1 / 1) = 20
    assert task.reward(state=grid([2, 1, 0, 0]), action=0, next_state=grid([3, 0, 0, 0])) == 20.0
    # rho = 1/4 -> 2/4: r = 10 (1 + (1/4) / (3/4)) = 40 / 3
    assert task.reward(state=grid([3, 2, 1, 1]), action=1, next_state=grid([3, 3, 1, 2])) == pytest.approx(
        40.0 / 3.0, rel=1e-12
    )


def test_reward_actions_are_row_major_cells():
    task = RopeReshapeTask({})
    before = grid([0, 0, 0, 0], [3, 3, 2, 1])
    after = grid([0, 0, 0, 0], [3, 3, 3, 1])
    assert task.reward(state=before, action=1 * 4 + 2, next_state=after) == 15.0
    # action 2 is cell (0, 2): background, a void grasp
    assert task.reward(state=before, action=2, next_state=after) == 0.0


def test_reward_is_half_the_gain_on_an_overlap_loss_or_no_change():
    task = RopeReshapeTask({})
    before = grid([3, 3, 2, 1], [0, 0, 0, 0])
    worse = grid([3, 2, 2, 1], [0, 0, 0, 0])
    assert task.reward(state=before, action=2, next_state=worse) == 5.0
    assert task.reward(state=before, action=2, next_state=before) == 5.0


@pytest.mark.parametrize("action", [3, 4, 7])  # a target-only cell and two background cells
def test_reward_is_zero_for_a_void_grasp(action):
    task = RopeReshapeTask({})
    before = grid([3, 3, 2, 1], [0, 0, 0, 0])
    after = grid([3, 3, 3, 3], [0, 0, 0, 0])
    assert task.reward(state=before, action=action, next_state=after) == 0.0


def test_reward_gain_comes_from_the_config():
    task = RopeReshapeTask({"reward_gain": 4.0})
    before = grid([3, 3, 2, 1])
    assert task.reward(state=before, action=2, next_state=grid([3, 3, 3, 1])) == 6.0
    assert task.reward(state=before, action=2, next_state=grid([3, 2, 2, 1])) == 2.0


def test_success_needs_an_overlap_strictly_above_the_threshold():
    task = RopeReshapeTask({})
    assert task.is_success(grid([3] * 9 + [2])) is False  # rho = 9/10 = 0.9 exactly
    assert task.is_success(grid([3] * 10 + [1])) is True  # rho = 10/11
    assert task.is_success(grid([0] * 4)) is False  # nothing occupied: rho = 0
    half = RopeReshapeTask({"success_threshold": 0.5})
    assert half.is_success(grid([3, 2, 0, 0])) is False  # rho = 0.5
    assert half.is_success(grid([3, 3, 2, 0])) is True  # rho = 2/3


def test_episodes_are_truncated_at_max_steps():
    task = RopeReshapeTask({})
    assert [task.is_truncated(step=s) for s in (0, 17, 18, 19)] == [False, False, True, True]
    short = RopeReshapeTask({"max_steps": 3})
    assert [short.is_truncated(step=s) for s in (1, 2, 3, 4)] == [False, False, True, True]
