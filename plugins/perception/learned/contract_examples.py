"""The contract-test kit's inputs for the learned rope perceptions: a rope at the scale they were trained for.

The kit's generic example is a 32x20 image whose curve is 3 px thick: fitted to the networks'
320x208 input it would be a 30 px band, nothing like a rope. These are a 320x200 view of a 0.5 m
rope 5 px wide (a 12 mm rope under the paper's camera, 960x600 at a third, as the networks see
it) on a light, slightly noisy table, and the same table without it.
"""

from __future__ import annotations

import numpy as np

from manipipe.core.testing.examples import (
    SURFACE_HEIGHT,
    ContractExamples,
    draw_polyline,
    example_camera,
    example_curve_world,
)
from manipipe.core.types import CameraImage, GroundTruth, Observation

__all__ = ["learned_contract_examples"]

WIDTH, HEIGHT = 320, 200
ROPE_PX = 5.0


def learned_contract_examples(rng: np.random.Generator) -> ContractExamples:
    """A rope on a table and the bare table, both 320x200, drawn from ``rng``."""
    camera = example_camera(WIDTH, HEIGHT)
    world = example_curve_world(rng, length=0.5)
    path = camera.project(world)
    mask = draw_polyline(path, width=WIDTH, height=HEIGHT, thickness_px=ROPE_PX)
    table = np.clip(rng.normal(215.0, 6.0, (HEIGHT, WIDTH, 3)), 0, 255).astype(np.uint8)
    rgb = table.copy()
    rgb[mask] = (35, 32, 30)
    seen = Observation(images={"top": CameraImage(rgb=rgb, camera=camera)},
                       ground_truth=GroundTruth(cable_vertices=world, cable_mask=mask), table_height=SURFACE_HEIGHT)
    blank = Observation(images={"top": CameraImage(rgb=table, camera=camera)}, table_height=SURFACE_HEIGHT)
    return ContractExamples(observation=seen, blank_observation=blank)
