"""The ``ariadne`` perception plugin: a walk on the superpixel graph between the rope's end points.

This module is the light registration module: it imports neither scikit-image, SciPy, Numba nor OpenCV;
the component class is resolved from a ``"module:attribute"`` string only when it is built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

from .config import AriadneConfig

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["AriadneConfig", "manipipe_register"]


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Register the ``ariadne`` perception component."""
    registry.add(
        "perception",
        "ariadne",
        factory="manipipe.plugins.perception.ariadne.perception:AriadnePerception",
        config=AriadneConfig,
        requires=("cv2", "skimage", "scipy", "numba"),
        description="Ariadne: SLIC superpixels, the most likely walk between the rope's end points, its B-spline",
        # the kit's example rope is 2 px thick on a 32x20 image: a 3 px opening would erase it
        contract_params={"threshold": {"keep": "all", "open_kernel": 0, "min_area_px": 10}},
    )
