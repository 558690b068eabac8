"""Pinhole camera model: projection of world points and back-projection onto the table plane.

Conventions:

* The camera frame is OpenCV's: x to the right of the image, y down the image, z forward (along
  the optical axis). ``world_from_camera`` maps camera-frame coordinates to world coordinates.
* Pixel coordinates ``(u, v)`` are continuous: the pixel in column ``c`` and row ``r`` covers
  ``u in [c, c + 1)`` and ``v in [r, r + 1)``, so its centre is ``(c + 0.5, r + 0.5)``. A centred
  camera therefore has its principal point at ``(width / 2, height / 2)``.
* The table is a horizontal plane ``z = plane_z`` of the world frame (world z points up).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InvalidInputError
from .validation import finite_array, finite_float, integer, rigid_transform

__all__ = ["CameraModel"]

_PARALLEL_TOL = 1e-12

_DICT_KEYS = ("width", "height", "fx", "fy", "cx", "cy", "world_from_camera")


@dataclass(frozen=True, eq=False)
class CameraModel:
    """A pinhole camera with intrinsics and a camera-to-world pose.

    Attributes:
        width: Image width in pixels.
        height: Image height in pixels.
        fx: Focal length along u, in pixels.
        fy: Focal length along v, in pixels.
        cx: Principal point u, in pixels (continuous convention, see module docstring).
        cy: Principal point v, in pixels.
        world_from_camera: 4x4 rigid transform from the OpenCV camera frame to the world frame.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    world_from_camera: NDArray[np.float64]

    def __post_init__(self) -> None:
        object.__setattr__(self, "width", integer("width", self.width, minimum=1))
        object.__setattr__(self, "height", integer("height", self.height, minimum=1))
        object.__setattr__(self, "fx", finite_float("fx", self.fx, positive=True))
        object.__setattr__(self, "fy", finite_float("fy", self.fy, positive=True))
        object.__setattr__(self, "cx", finite_float("cx", self.cx))
        object.__setattr__(self, "cy", finite_float("cy", self.cy))
        object.__setattr__(self, "world_from_camera", rigid_transform("world_from_camera", self.world_from_camera))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CameraModel):
            return NotImplemented
        return (
            (self.width, self.height, self.fx, self.fy, self.cx, self.cy)
            == (other.width, other.height, other.fx, other.fy, other.cx, other.cy)
        ) and bool(np.array_equal(self.world_from_camera, other.world_from_camera))

    def __hash__(self) -> int:
        return hash((self.width, self.height, self.fx, self.fy, self.cx, self.cy, self.world_from_camera.tobytes()))

    @classmethod
    def look_at(
        cls,
        *,
        eye: ArrayLike,
        target: ArrayLike,
        up: ArrayLike = (0.0, 1.0, 0.0),
        width: int,
        height: int,
        fovy_deg: float,
    ) -> CameraModel:
        """Build a centred camera at ``eye`` looking at ``target``.

        The image "up" direction (-y of the camera) is the component of ``up`` orthogonal to the
        viewing direction. The default ``up = (0, 1, 0)`` suits an overhead camera looking down
        world -z: world +x appears to the right of the image and world +y towards its top.

        Args:
            eye: Camera centre in world coordinates.
            target: A point the optical axis passes through.
            up: World direction that should appear upwards in the image (not parallel to the view).
            width: Image width in pixels.
            height: Image height in pixels.
            fovy_deg: Vertical field of view in degrees, in (0, 180).

        Returns:
            A camera with square pixels (``fx == fy``) and principal point ``(width/2, height/2)``.

        Raises:
            InvalidInputError: On bad shapes, ``eye == target``, ``up`` parallel to the view or a bad fov.
        """
        eye_w = finite_array("eye", eye, shape=(3,))
        target_w = finite_array("target", target, shape=(3,))
        up_w = finite_array("up", up, shape=(3,))
        width_i = integer("width", width, minimum=1)
        height_i = integer("height", height, minimum=1)
        fovy = finite_float("fovy_deg", fovy_deg)
        if not 0.0 < fovy < 180.0:
            raise InvalidInputError(f"fovy_deg: expected a value in (0, 180) degrees, got {fovy_deg!r}")
        forward = target_w - eye_w
        norm = float(np.linalg.norm(forward))
        if norm <= 0.0:
            raise InvalidInputError("target: expected a point different from eye")
        z_axis = forward / norm
        x_axis = np.cross(z_axis, up_w)
        x_norm = float(np.linalg.norm(x_axis))
        if x_norm <= 1e-9 * max(float(np.linalg.norm(up_w)), 1e-300):
            raise InvalidInputError(
                f"up: expected a direction not parallel to the viewing direction {z_axis.tolist()}, got {up_w.tolist()}"
            )
        x_axis = x_axis / x_norm
        y_axis = np.cross(z_axis, x_axis)
        pose = np.eye(4)
        pose[:3, 0] = x_axis
        pose[:3, 1] = y_axis
        pose[:3, 2] = z_axis
        pose[:3, 3] = eye_w
        f = (height_i / 2.0) / math.tan(math.radians(fovy) / 2.0)
        return cls(
            width=width_i,
            height=height_i,
            fx=f,
            fy=f,
            cx=width_i / 2.0,
            cy=height_i / 2.0,
            world_from_camera=pose,
        )

    @property
    def intrinsic_matrix(self) -> NDArray[np.float64]:
        """The 3x3 matrix K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def camera_from_world(self) -> NDArray[np.float64]:
        """The 4x4 rigid transform from world to camera coordinates (inverse of the pose)."""
        rot = self.world_from_camera[:3, :3]
        out = np.eye(4)
        out[:3, :3] = rot.T
        out[:3, 3] = -rot.T @ self.world_from_camera[:3, 3]
        return out

    def project(self, points_world: ArrayLike) -> NDArray[np.float64]:
        """Project world points to pixel coordinates.

        Args:
            points_world: (N, 3) world points, all strictly in front of the camera.

        Returns:
            (N, 2) float pixel coordinates (u, v).

        Raises:
            InvalidInputError: On a bad shape, non-finite values or a point not in front of the camera.
        """
        pts = finite_array("points_world", points_world, shape=("N", 3))
        cam = self.camera_from_world
        pc = pts @ cam[:3, :3].T + cam[:3, 3]
        behind = np.flatnonzero(pc[:, 2] <= 0.0)
        if behind.size:
            raise InvalidInputError(
                f"points_world: expected points in front of the camera (camera z > 0); "
                f"point {int(behind[0])} has camera z = {pc[behind[0], 2]:.6g}"
            )
        u = self.fx * pc[:, 0] / pc[:, 2] + self.cx
        v = self.fy * pc[:, 1] / pc[:, 2] + self.cy
        return np.stack([u, v], axis=1)

    def pixel_to_plane(self, pixels: ArrayLike, *, plane_z: float) -> NDArray[np.float64]:
        """Intersect the viewing rays of pixels with the horizontal world plane ``z = plane_z``.

        Args:
            pixels: (N, 2) pixel coordinates (u, v).
            plane_z: Height of the plane in world coordinates.

        Returns:
            (N, 3) world points; their z equals ``plane_z``.

        Raises:
            InvalidInputError: On bad input, when a ray is parallel to the plane or the plane
                is behind the camera along a ray.
        """
        px = finite_array("pixels", pixels, shape=("N", 2))
        z = finite_float("plane_z", plane_z)
        rays_cam = np.stack([(px[:, 0] - self.cx) / self.fx, (px[:, 1] - self.cy) / self.fy, np.ones(len(px))], axis=1)
        rot = self.world_from_camera[:3, :3]
        origin = self.world_from_camera[:3, 3]
        rays = rays_cam @ rot.T
        dz = rays[:, 2]
        parallel = np.flatnonzero(np.abs(dz) <= _PARALLEL_TOL * np.linalg.norm(rays, axis=1))
        if parallel.size:
            i = int(parallel[0])
            raise InvalidInputError(
                f"pixels: the ray of pixel {i} {px[i].tolist()} is parallel to the plane z = {z:.6g}; "
                "expected pixels whose rays cross the plane"
            )
        lam = (z - origin[2]) / dz
        behind = np.flatnonzero(lam <= 0.0)
        if behind.size:
            i = int(behind[0])
            raise InvalidInputError(
                f"plane_z: the plane z = {z:.6g} is behind the camera along the ray of pixel {i} "
                f"{px[i].tolist()}; expected a plane in front of the camera"
            )
        out = np.asarray(origin + lam[:, None] * rays, dtype=np.float64)
        out[:, 2] = z
        return out

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict of the camera (plain ints, floats and nested lists)."""
        return {
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "world_from_camera": self.world_from_camera.tolist(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CameraModel:
        """Rebuild a camera from :meth:`to_dict` output.

        Raises:
            InvalidInputError: On missing or unknown keys or bad values.
        """
        if not isinstance(data, Mapping):
            raise InvalidInputError(
                f"camera: expected a mapping with keys {list(_DICT_KEYS)}, got {type(data).__name__}"
            )
        missing = [k for k in _DICT_KEYS if k not in data]
        if missing:
            raise InvalidInputError(f"camera: missing keys {missing}; expected keys {list(_DICT_KEYS)}")
        unknown = sorted(str(k) for k in data if k not in _DICT_KEYS)
        if unknown:
            raise InvalidInputError(f"camera: unknown keys {unknown}; expected keys {list(_DICT_KEYS)}")
        pose = data["world_from_camera"]
        if not _is_numeric_nested(pose):
            raise InvalidInputError("world_from_camera: expected a 4x4 nested list of numbers")
        return cls(
            width=data["width"],
            height=data["height"],
            fx=data["fx"],
            fy=data["fy"],
            cx=data["cx"],
            cy=data["cy"],
            world_from_camera=pose,
        )


def _is_numeric_nested(value: object) -> bool:
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "iuf"
    if isinstance(value, Sequence) and not isinstance(value, str | bytes):
        return all(_is_numeric_nested(v) for v in value)
    return isinstance(value, numbers.Real) and not isinstance(value, bool)
