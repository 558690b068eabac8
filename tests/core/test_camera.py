from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest

from manipipe.core.camera import CameraModel
from manipipe.core.errors import InvalidInputError

F_60 = 300.0 / math.tan(math.radians(30.0))  # fy for a 600 px tall image and a 60 degree vertical fov


def overhead() -> CameraModel:
    return CameraModel.look_at(eye=(0.6, 0.0, 1.0), target=(0.6, 0.0, 0.0), width=960, height=600, fovy_deg=60.0)


def oblique() -> CameraModel:
    return CameraModel.look_at(eye=(0.0, -1.0, 1.0), target=(0.0, 0.0, 0.0), width=960, height=600, fovy_deg=60.0)


def test_look_at_overhead_intrinsics_and_pose():
    cam = overhead()
    assert (cam.width, cam.height) == (960, 600)
    assert cam.fx == pytest.approx(F_60, rel=1e-15)
    assert cam.fy == cam.fx
    assert (cam.cx, cam.cy) == (480.0, 300.0)
    np.testing.assert_allclose(
        cam.intrinsic_matrix, [[F_60, 0.0, 480.0], [0.0, F_60, 300.0], [0.0, 0.0, 1.0]], rtol=1e-15
    )
    # Default up = world +y: camera x = world +x, camera y (down the image) = world -y, z = world -z.
    expected_pose = np.array([[1.0, 0.0, 0.0, 0.6], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 1.0], [0.0, 0.0, 0.0, 1.0]])
    np.testing.assert_allclose(cam.world_from_camera, expected_pose, atol=1e-15)
    np.testing.assert_allclose(cam.camera_from_world @ cam.world_from_camera, np.eye(4), atol=1e-15)


def test_overhead_projection_by_hand():
    cam = overhead()
    uv = cam.project([[0.6, 0.0, 0.0], [0.7, 0.0, 0.0], [0.6, 0.1, 0.0], [0.6, 0.0, 0.5]])
    np.testing.assert_allclose(
        uv,
        [
            [480.0, 300.0],
            [480.0 + 0.1 * F_60, 300.0],  # world +x -> image right
            [480.0, 300.0 - 0.1 * F_60],  # world +y -> image up
            [480.0, 300.0],
        ],
        rtol=1e-12,
    )


def test_oblique_projection_by_hand():
    cam = oblique()
    # Camera axes: x = (1, 0, 0), y = (0, -1, -1)/sqrt2, z = (0, 1, -1)/sqrt2.
    # The point (0.1, 0, 0) is at camera (0.1, 0, sqrt2).
    uv = cam.project([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    np.testing.assert_allclose(uv, [[480.0, 300.0], [480.0 + F_60 * 0.1 / math.sqrt(2.0), 300.0]], rtol=1e-12)


@pytest.mark.parametrize("make", [overhead, oblique])
@pytest.mark.parametrize("plane_z", [0.0, 0.05])
def test_project_pixel_to_plane_round_trip(make, plane_z):
    cam = make()
    xs, ys = np.meshgrid(np.linspace(-0.3, 0.3, 7), np.linspace(-0.2, 0.4, 5))
    pts = np.stack([xs.ravel() + 0.3, ys.ravel(), np.full(xs.size, plane_z)], axis=1)
    uv = cam.project(pts)
    back = cam.pixel_to_plane(uv, plane_z=plane_z)
    np.testing.assert_allclose(back, pts, atol=1e-12)
    assert np.all(back[:, 2] == plane_z)
    np.testing.assert_allclose(cam.project(back), uv, atol=1e-9)


def test_pixel_to_plane_centre_pixel_hits_target():
    np.testing.assert_allclose(oblique().pixel_to_plane([[480.0, 300.0]], plane_z=0.0), [[0.0, 0.0, 0.0]], atol=1e-12)


def test_pixel_to_plane_parallel_ray_is_an_error():
    cam = CameraModel.look_at(
        eye=(0.0, 0.0, 1.0), target=(1.0, 0.0, 1.0), up=(0.0, 0.0, 1.0), width=640, height=480, fovy_deg=45.0
    )
    with pytest.raises(InvalidInputError, match="parallel"):
        cam.pixel_to_plane([[320.0, 240.0]], plane_z=0.0)


def test_pixel_to_plane_plane_behind_camera_is_an_error():
    with pytest.raises(InvalidInputError, match=r"plane_z.*behind the camera"):
        overhead().pixel_to_plane([[480.0, 300.0]], plane_z=2.0)


def test_project_point_behind_camera_is_an_error():
    with pytest.raises(InvalidInputError, match=r"points_world.*point 1"):
        overhead().project([[0.6, 0.0, 0.0], [0.6, 0.0, 1.5]])


def test_dict_round_trip_through_json():
    cam = oblique()
    data = json.loads(json.dumps(cam.to_dict()))
    again = CameraModel.from_dict(data)
    assert again == cam
    assert hash(again) == hash(cam)
    assert again.world_from_camera.flags.writeable is False


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"width": 0}, "width"),
        ({"height": 2.5}, "height"),
        ({"fx": -1.0}, "fx"),
        ({"fy": float("nan")}, "fy"),
        ({"cx": float("inf")}, "cx"),
        ({"world_from_camera": np.eye(3)}, "world_from_camera.*4x4"),
        ({"world_from_camera": np.diag([1.0, 1.0, -1.0, 1.0])}, "world_from_camera.*rotation"),
        ({"world_from_camera": np.full((4, 4), np.nan)}, "world_from_camera.*finite"),
    ],
)
def test_constructor_validation(kwargs, fragment):
    base: dict[str, Any] = {
        "width": 64,
        "height": 48,
        "fx": 50.0,
        "fy": 50.0,
        "cx": 32.0,
        "cy": 24.0,
        "world_from_camera": np.eye(4),
    }
    base.update(kwargs)
    with pytest.raises(InvalidInputError, match=fragment):
        CameraModel(**base)


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"eye": (0.0, 0.0, 1.0), "target": (0.0, 0.0, 1.0)}, "target"),
        ({"eye": (0.0, 0.0, 1.0), "target": (0.0, 0.0, 0.0), "up": (0.0, 0.0, 1.0)}, "up.*parallel"),
        ({"eye": (0.0, 0.0), "target": (0.0, 0.0, 0.0)}, "eye"),
        ({"eye": (0.0, 0.0, 1.0), "target": (0.0, 0.0, 0.0), "fovy_deg": 180.0}, "fovy_deg"),
    ],
)
def test_look_at_validation(kwargs, fragment):
    args = {"width": 64, "height": 48, "fovy_deg": 60.0, **kwargs}
    with pytest.raises(InvalidInputError, match=fragment):
        CameraModel.look_at(**args)


def test_point_array_validation():
    cam = overhead()
    with pytest.raises(InvalidInputError, match=r"points_world.*\(N, 3\)"):
        cam.project([[0.0, 0.0]])
    with pytest.raises(InvalidInputError, match=r"pixels.*\(N, 2\)"):
        cam.pixel_to_plane([1.0, 2.0], plane_z=0.0)
    with pytest.raises(InvalidInputError, match=r"pixels.*finite"):
        cam.pixel_to_plane([[np.nan, 2.0]], plane_z=0.0)


def test_from_dict_validation():
    data = overhead().to_dict()
    with pytest.raises(InvalidInputError, match=r"missing keys.*fx"):
        CameraModel.from_dict({k: v for k, v in data.items() if k != "fx"})
    with pytest.raises(InvalidInputError, match=r"unknown keys.*extra"):
        CameraModel.from_dict({**data, "extra": 1})
    with pytest.raises(InvalidInputError, match="world_from_camera"):
        CameraModel.from_dict({**data, "world_from_camera": "eye"})
