"""The privileged ``ground_truth`` perception: exact mask, key points in the rope's true order."""

from __future__ import annotations

import numpy as np

from manipipe.core.testing.examples import example_blank_observation, example_curve_observation
from manipipe.core.types import GroundTruth, Observation
from manipipe.plugins.perception.ground_truth.perception import GroundTruthPerception
from manipipe.plugins.tasks.rope_reshape.dlo.path import path_length


def test_path_is_the_projected_vertices_in_order_and_the_mask_is_the_ground_truth() -> None:
    observation, _ = example_curve_observation(np.random.default_rng(3), width=64, height=40)
    percept = GroundTruthPerception({"n_keypoints": 30}).perceive(observation, rng=np.random.default_rng(0))
    assert percept.found and percept.path is not None and percept.mask is not None
    assert observation.ground_truth is not None and observation.ground_truth.cable_vertices is not None
    np.testing.assert_array_equal(percept.mask, observation.ground_truth.cable_mask)
    projected = observation.image().camera.project(observation.ground_truth.cable_vertices)
    ends = {tuple(np.round(projected[0], 6)), tuple(np.round(projected[-1], 6))}
    assert {tuple(np.round(percept.path[0], 6)), tuple(np.round(percept.path[-1], 6))} == ends
    assert tuple(percept.path[0]) <= tuple(percept.path[-1])
    assert len(percept.path) == 30
    assert abs(path_length(percept.path) - path_length(projected)) < 0.05 * path_length(projected)
    steps = np.linalg.norm(np.diff(percept.path, axis=0), axis=1)
    assert steps.max() - steps.min() < 0.05 * steps.mean() + 1e-6  # equally spaced along the rope


def test_a_self_crossing_rope_keeps_its_vertex_order() -> None:
    """Where a rope crosses itself a tracer can take the crossing; the vertex order cannot."""
    observation, _ = example_curve_observation(np.random.default_rng(1), width=64, height=40)
    t = np.linspace(0.0, 1.0, 41)
    loop = np.column_stack([0.12 * np.sin(2 * np.pi * t), 0.06 * np.sin(4 * np.pi * t), np.zeros_like(t)])  # a figure 8
    truth = observation.ground_truth
    assert truth is not None
    crossing = Observation(images=observation.images, table_height=observation.table_height,
                           ground_truth=GroundTruth(cable_vertices=loop, cable_mask=truth.cable_mask))
    percept = GroundTruthPerception({"n_keypoints": 81}).perceive(crossing, rng=np.random.default_rng(0))
    assert percept.path is not None
    projected = crossing.image().camera.project(loop)
    if tuple(projected[0]) > tuple(projected[-1]):
        projected = projected[::-1]
    # key point k is the point at arc length k L / (n - 1) along the vertices in order (not along a crossing)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(projected, axis=0), axis=1))])
    wanted = np.linspace(0.0, arc[-1], 81)
    expected = np.column_stack([np.interp(wanted, arc, projected[:, 0]), np.interp(wanted, arc, projected[:, 1])])
    np.testing.assert_allclose(percept.path, expected, atol=1e-6)


def test_without_ground_truth_nothing_is_found_with_a_reason() -> None:
    percept = GroundTruthPerception().perceive(example_blank_observation(), rng=np.random.default_rng(0))
    assert not percept.found and "ground truth" in percept.reason
