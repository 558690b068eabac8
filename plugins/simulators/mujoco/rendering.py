"""Offscreen rendering for the MuJoCo backend: GL backend selection, RGB frames and ground-truth masks.

MuJoCo picks its OpenGL platform from ``MUJOCO_GL`` when it is first imported, and PyOpenGL from
``PYOPENGL_PLATFORM`` when it is first loaded; a backend whose system library is missing can break
the import for good. So :func:`select_backend` respects an existing ``MUJOCO_GL``, and otherwise
probes each candidate (EGL, then OSMesa) in a subprocess before setting the variables here. When
MuJoCo was imported earlier without ``MUJOCO_GL`` (its GL context then defaults to GLFW, which needs
a display), the chosen backend's context class is installed in MuJoCo's ``gl_context`` module.
"""

from __future__ import annotations

import atexit
import importlib
import os
import subprocess
import sys
import weakref
from collections.abc import Callable, Collection, Mapping
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from manipipe.core.errors import ManipipeError

__all__ = ["INSTALL_HINT", "OffscreenRenderer", "import_mujoco", "select_backend"]

CANDIDATES: tuple[str, ...] = ("egl", "osmesa")
"""Offscreen backends tried by ``auto``, in order."""

PACKAGES: dict[str, str] = {"egl": "libegl1 libgl1-mesa-dri", "osmesa": "libosmesa6"}
"""The Debian packages each backend needs."""

INSTALL_HINT = (
    "install an offscreen OpenGL library: `apt-get install libegl1 libgl1-mesa-dri` (MUJOCO_GL=egl) "
    "or `apt-get install libosmesa6` (MUJOCO_GL=osmesa)"
)

_DISABLED = ("disable", "disabled", "off", "false", "0")
_PROBE_TIMEOUT_S = 120.0
_PROBE_CODE = """
import mujoco
m = mujoco.MjModel.from_xml_string(
    "<mujoco><visual><global offwidth='8' offheight='8'/></visual>"
    "<worldbody><light pos='0 0 1'/><geom size='0.1'/></worldbody></mujoco>")
d = mujoco.MjData(m)
mujoco.mj_forward(m, d)
r = mujoco.Renderer(m, 8, 8)
r.update_scene(d)
r.render()
r.close()
"""

_selected: str | None = None
_probe_results: dict[str, str | None] = {}


def import_mujoco() -> ModuleType:
    """Import ``mujoco``; a ``MUJOCO_GL`` naming a missing GL library becomes one clear :class:`ManipipeError`.

    MuJoCo loads the backend's GL library while it is imported, and fails with an AttributeError
    deep inside PyOpenGL when the library is missing.
    """
    try:
        import mujoco
    except ImportError:
        raise
    except Exception as error:
        backend = os.environ.get("MUJOCO_GL", "").strip().lower()
        hint = (f"`apt-get install {PACKAGES[backend]}`, or unset MUJOCO_GL to pick a working backend"
                if backend in PACKAGES else INSTALL_HINT)
        raise ManipipeError(f"importing mujoco failed with MUJOCO_GL={backend!r} ({type(error).__name__}: {error}); "
                            f"{hint}") from error
    module: ModuleType = mujoco
    return module


def _probe(backend: str) -> str | None:
    """Render one tiny frame with ``backend`` in a fresh interpreter; None when it works, else why not."""
    env = dict(os.environ)
    env["MUJOCO_GL"] = backend
    env["PYOPENGL_PLATFORM"] = backend
    try:
        done = subprocess.run([sys.executable, "-c", _PROBE_CODE], env=env, capture_output=True, text=True,
                              timeout=_PROBE_TIMEOUT_S, check=False)
    except (OSError, subprocess.SubprocessError) as error:
        return f"probe failed to run ({error})"
    if done.returncode == 0:
        return None
    lines = [line.strip() for line in (done.stderr or done.stdout).splitlines() if line.strip()]
    reason = lines[-1] if lines else f"exit code {done.returncode}"
    return reason if len(reason) <= 160 else reason[:157] + "..."


def _install_context(backend: str) -> None:
    """Make MuJoCo's already-imported ``gl_context`` module use ``backend``'s GL context class."""
    gl_context = sys.modules.get("mujoco.rendering.classic.gl_context")
    if gl_context is None or getattr(gl_context, "_MUJOCO_GL", None) == backend:
        return
    if backend not in ("egl", "osmesa", "glfw"):
        return
    try:
        module = importlib.import_module(f"mujoco.{backend}")
    except Exception as error:
        raise ManipipeError(f"MuJoCo cannot load its {backend} GL context ({error}); {INSTALL_HINT}") from error
    setattr(gl_context, "GLContext", module.GLContext)  # noqa: B010 - a foreign module's global
    setattr(gl_context, "_MUJOCO_GL", backend)  # noqa: B010


def select_backend(preference: str = "auto") -> str:
    """Choose the offscreen GL backend, set ``MUJOCO_GL`` / ``PYOPENGL_PLATFORM`` and return its name.

    Args:
        preference: ``auto`` (EGL, then OSMesa), ``egl`` or ``osmesa``. An existing ``MUJOCO_GL``
            always wins over ``auto``; it must agree with an explicit choice.

    Raises:
        ManipipeError: One line naming the Debian packages to install when no backend works, or
            when ``MUJOCO_GL`` contradicts an explicit choice or disables rendering.
    """
    global _selected
    if preference not in ("auto", *CANDIDATES):
        raise ManipipeError(f"render_backend: expected auto, egl or osmesa, got {preference!r}")
    existing = os.environ.get("MUJOCO_GL", "").strip().lower()
    if existing:
        if existing in _DISABLED:
            raise ManipipeError(f"MUJOCO_GL={existing!r} disables rendering; unset it or set egl or osmesa")
        if preference != "auto" and existing != preference:
            raise ManipipeError(
                f"render_backend is {preference!r} but MUJOCO_GL={existing!r} is set; make them agree or unset one"
            )
        _install_context(existing)
        _selected = existing
        return existing
    if _selected is not None and preference in ("auto", _selected):
        os.environ["MUJOCO_GL"] = _selected
        return _selected
    platform = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    candidates = CANDIDATES if preference == "auto" else (preference,)
    if platform in CANDIDATES:
        candidates = tuple(c for c in candidates if c == platform) or candidates
    reasons: list[str] = []
    for backend in candidates:
        if backend not in _probe_results:
            _probe_results[backend] = _probe(backend)
        reason = _probe_results[backend]
        if reason is None:
            os.environ["MUJOCO_GL"] = backend
            os.environ.setdefault("PYOPENGL_PLATFORM", backend)
            _install_context(backend)
            _selected = backend
            return backend
        reasons.append(f"{backend}: {reason}")
    packages = " or ".join(f"`apt-get install {PACKAGES[c]}` ({c})" for c in candidates)
    raise ManipipeError(f"no offscreen OpenGL backend works for MuJoCo rendering ({'; '.join(reasons)}); "
                        f"install {packages}, or set MUJOCO_GL")


_live: weakref.WeakSet[OffscreenRenderer] = weakref.WeakSet()


@atexit.register
def _close_all() -> None:
    """Free GL contexts before interpreter shutdown (OSMesa cannot free them during teardown)."""
    for renderer in list(_live):
        renderer.close()


class OffscreenRenderer:
    """Renders one fixed camera of a model offscreen: RGB frames and segmentation masks.

    Args:
        model: the compiled ``mujoco.MjModel``.
        width: image width (px), at most the model's offscreen buffer width.
        height: image height (px).
        camera: the name of the model camera to render.
        backend: ``auto``, ``egl`` or ``osmesa`` (see :func:`select_backend`).
        shadows: whether lights cast shadows (3-4x slower on a CPU renderer).
        hidden_groups: geom groups never drawn (the gripper lives in one).
        flex_vertices: draw flex vertices as spheres, which closes the seams between a 1D flex's
            edge capsules (the rope would otherwise show light cracks at every vertex).
        overlay: called with the ``mujoco.MjvScene`` after every scene update, before rendering, to add
            geoms of its own (a banded cable's coloured segments); what it adds is drawn in both the
            RGB and the segmentation render.
    """

    def __init__(self, model: Any, *, width: int, height: int, camera: str, backend: str = "auto",
                 shadows: bool = False, hidden_groups: tuple[int, ...] = (5,), flex_vertices: bool = True,
                 overlay: Callable[[Any], None] | None = None) -> None:
        self.backend = select_backend(backend)
        mujoco = import_mujoco()
        self._mujoco = mujoco
        self._model = model
        self.width = int(width)
        self.height = int(height)
        self._camera = camera
        try:
            self._renderer: Any = mujoco.Renderer(model, height=self.height, width=self.width)
        except ManipipeError:
            raise
        except Exception as error:
            raise ManipipeError(
                f"MuJoCo cannot create a {self.backend} offscreen renderer ({type(error).__name__}: "
                f"{str(error).splitlines()[0] if str(error) else ''}); {INSTALL_HINT}"
            ) from error
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        self._option = mujoco.MjvOption()
        for group in hidden_groups:
            self._option.geomgroup[group] = 0
        self._option.flags[mujoco.mjtVisFlag.mjVIS_FLEXVERT] = bool(flex_vertices)
        self._overlay = overlay
        _live.add(self)

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has freed the GL context."""
        return self._renderer is None

    def _update(self, data: Any) -> Any:
        if self._renderer is None:
            raise ManipipeError("the renderer is closed")
        self._renderer.update_scene(data, camera=self._camera, scene_option=self._option)
        if self._overlay is not None:
            self._overlay(self._renderer.scene)
        return self._renderer

    def rgb(self, data: Any) -> NDArray[np.uint8]:
        """An ``(H, W, 3)`` uint8 frame of the camera."""
        frame = self._update(data).render()
        return np.ascontiguousarray(frame, dtype=np.uint8)

    def mask(self, data: Any, *, objtype: int | None = None, objid: int | None = None) -> NDArray[np.bool_]:
        """An ``(H, W)`` mask of the pixels showing objects of type ``objtype`` (and id ``objid``).

        One segmentation render (flat ID colours, so occlusion is exact); ``objtype`` defaults to
        ``mjOBJ_FLEX``, the rope.
        """
        kind = int(self._mujoco.mjtObj.mjOBJ_FLEX) if objtype is None else int(objtype)
        return self.masks(data, {"mask": (kind, None if objid is None else (int(objid),))})["mask"]

    def masks(self, data: Any,
              wanted: Mapping[str, tuple[int, Collection[int] | None]]) -> dict[str, NDArray[np.bool_]]:
        """Several masks from one segmentation render: name -> the pixels of objects ``(objtype, ids or None: all)``.

        No render happens when none of the objects is in the scene (every mask is empty then).
        """
        mujoco = self._mujoco
        renderer = self._update(data)
        scene = renderer.scene
        geoms = scene.geoms[: scene.ngeom]
        segids = {name: [g.segid + 1 for g in geoms if g.objtype == kind and (ids is None or g.objid in ids)
                         and g.segid >= 0] for name, (kind, ids) in wanted.items()}
        empty = np.zeros((self.height, self.width), dtype=bool)
        if not any(segids.values()):
            return {name: empty.copy() for name in wanted}
        flags = scene.flags.copy()
        try:
            scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
            scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
            ids = renderer.render()
        finally:
            np.copyto(scene.flags, flags)
        packed = (ids[..., 0].astype(np.uint32) | (ids[..., 1].astype(np.uint32) << 8)
                  | (ids[..., 2].astype(np.uint32) << 16))
        out: dict[str, NDArray[np.bool_]] = {}
        for name, wanted_ids in segids.items():
            if not wanted_ids:
                out[name] = empty.copy()
            elif len(wanted_ids) == 1:
                out[name] = np.asarray(packed == np.uint32(wanted_ids[0]))
            else:
                out[name] = np.isin(packed, np.asarray(wanted_ids, dtype=np.uint32))
        return out

    def close(self) -> None:
        """Free the GL context; calling it again does nothing."""
        renderer, self._renderer = getattr(self, "_renderer", None), None
        if renderer is not None:
            renderer.close()
        _live.discard(self)
