"""Rendering for the PyBullet backend: camera matrices from a :class:`CameraModel`, RGB frames and masks.

PyBullet takes OpenGL matrices (column-major, 16 floats). :func:`view_matrix` is the OpenCV
``camera_from_world`` of the :class:`~manipipe.core.camera.CameraModel` with its y and z axes
flipped (OpenGL cameras look down -z with y up); :func:`projection_matrix` is the pinhole's
intrinsics as an OpenGL frustum. PyBullet's TinyRenderer samples each pixel at its corner, not its
centre (measured: a world point lands +0.5 px in u and -0.5 px in v from ``CameraModel.project``
with the textbook matrix), so the frustum is shifted by half a pixel to put every world point on
the pixel ``CameraModel.project`` gives it (residual below 0.15 px).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from manipipe.core.camera import CameraModel
from manipipe.core.scenes.description import LightingConfig

from .model import import_pybullet

__all__ = ["PIXEL_SHIFT", "Frame", "TinyRenderer", "flat_colour", "projection_matrix", "view_matrix"]

p = import_pybullet()

PIXEL_SHIFT: tuple[float, float] = (-0.5, 0.5)
"""Principal-point shift ``(du, dv)`` (px) that aligns TinyRenderer's pixel sampling with the CameraModel."""

_GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def view_matrix(camera: CameraModel) -> NDArray[np.float64]:
    """The 4x4 OpenGL view matrix (world to an OpenGL camera frame: x right, y up, looking down -z)."""
    return np.asarray(_GL_FROM_CV @ camera.camera_from_world, dtype=np.float64)


def projection_matrix(camera: CameraModel, *, near: float, far: float,
                      shift: tuple[float, float] = PIXEL_SHIFT) -> NDArray[np.float64]:
    """The 4x4 OpenGL projection of the camera's intrinsics (principal point moved by ``shift`` px).

    Args:
        camera: the pinhole model.
        near: near clipping distance (m).
        far: far clipping distance (m).
        shift: ``(du, dv)`` added to the principal point; ``(0, 0)`` is the textbook matrix.
    """
    w, h = camera.width, camera.height
    cx, cy = camera.cx + shift[0], camera.cy + shift[1]
    out = np.zeros((4, 4))
    out[0, 0] = 2.0 * camera.fx / w
    out[0, 2] = 1.0 - 2.0 * cx / w
    out[1, 1] = 2.0 * camera.fy / h
    out[1, 2] = 2.0 * cy / h - 1.0
    out[2, 2] = -(far + near) / (far - near)
    out[2, 3] = -2.0 * far * near / (far - near)
    out[3, 2] = -1.0
    return out


def _gl(matrix: NDArray[np.float64]) -> list[float]:
    """Column-major flattening, as PyBullet's matrices are laid out."""
    return [float(v) for v in matrix.T.reshape(-1)]


@dataclass(frozen=True)
class Frame:
    """One TinyRenderer frame: RGB and the segmentation buffer (body id per pixel, -1 for background)."""

    rgb: NDArray[np.uint8]
    segmentation: NDArray[np.int32]


class TinyRenderer:
    """Renders one fixed camera of a physics client with PyBullet's CPU TinyRenderer (no GL, no display).

    Args:
        client: the physics client.
        camera: the pinhole model to render.
        lighting: the scene's light (direction, ambient / diffuse / specular, shadows).
        near: near clipping distance (m).
        far: far clipping distance (m). Keep the two close around the table: a 6 mm rope on a table
            2 m away z-fights with it when ``near`` is 1 cm.
    """

    def __init__(self, client: int, camera: CameraModel, lighting: LightingConfig, *, near: float,
                 far: float) -> None:
        self._client = client
        self.camera = camera
        self.width, self.height = camera.width, camera.height
        self.view = _gl(view_matrix(camera))
        self.projection = _gl(projection_matrix(camera, near=near, far=far))
        direction = np.asarray(lighting.direction, dtype=float)
        direction = direction / max(float(np.linalg.norm(direction)), 1e-12)
        self._flat: tuple[int, NDArray[np.uint8], NDArray[np.bool_]] | None = None
        self._light: dict[str, Any] = {
            "lightDirection": [float(v) for v in -direction],  # TinyRenderer points from the surface to the light
            "lightColor": [float(c) for c in lighting.colour],
            "lightAmbientCoeff": float(lighting.ambient),
            "lightDiffuseCoeff": float(lighting.diffuse),
            "lightSpecularCoeff": float(lighting.specular),
            "shadow": int(lighting.shadows),
        }

    def set_flat_table(self, body: int, colour: tuple[int, int, int], footprint: NDArray[np.bool_]) -> None:
        """Fill ``footprint``'s undrawn pixels with ``colour`` and ``body``'s id (the table, hidden from the renderer).

        A plain table under a directional light without shadows shades to one colour, and
        TinyRenderer spends ~85 ms of a 960x600 frame filling its full-screen quad; filling the
        same pixels afterwards gives the identical frame in ~15 ms.
        """
        if footprint.shape != (self.height, self.width):
            raise ValueError(f"footprint: expected shape {(self.height, self.width)}, got {footprint.shape}")
        self._flat = (int(body), np.asarray(colour, dtype=np.uint8), footprint)

    def render(self) -> Frame:
        """One frame: ``(H, W, 3)`` uint8 RGB and the ``(H, W)`` body-id segmentation, rows top-down."""
        _, _, rgba, _, seg = p.getCameraImage(self.width, self.height, self.view, self.projection,
                                              renderer=p.ER_TINY_RENDERER, physicsClientId=self._client,
                                              **self._light)
        rgb = np.ascontiguousarray(np.reshape(rgba, (self.height, self.width, 4))[..., :3], dtype=np.uint8)
        ids = np.reshape(np.asarray(seg, dtype=np.int32), (self.height, self.width))
        if self._flat is not None:
            body, colour, footprint = self._flat
            fill = footprint & (ids < 0)
            rgb[fill] = colour
            ids[fill] = body
        return Frame(rgb=rgb, segmentation=ids)


def flat_colour(client: int, camera: CameraModel, lighting: LightingConfig, body: int, *, near: float,
                far: float) -> tuple[int, int, int] | None:
    """The one colour ``body`` (the table) shows in a small frame of ``camera``, or None when it shows several."""
    small = CameraModel.look_at(eye=camera.world_from_camera[:3, 3],
                                target=camera.world_from_camera[:3, 3] + camera.world_from_camera[:3, 2],
                                up=-camera.world_from_camera[:3, 1], width=16, height=10,
                                fovy_deg=float(np.degrees(2.0 * np.arctan(camera.height / 2.0 / camera.fy))))
    frame = TinyRenderer(client, small, lighting, near=near, far=far)
    shown = frame.render()
    pixels = shown.rgb[shown.segmentation == body]
    if len(pixels) == 0 or np.any(pixels != pixels[0]):
        return None
    r, g, b = (int(c) for c in pixels[0])
    return r, g, b
