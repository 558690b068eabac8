"""The ``ariadne`` perception: a walk on SLIC superpixels between the rope's end points (real scikit-image, SciPy)."""

from __future__ import annotations

import itertools
import re
from typing import Any

import cv2
import numpy as np
import pytest
from pydantic import ValidationError
from scipy.spatial import cKDTree

from manipipe.core.camera import CameraModel
from manipipe.core.types import (
    ActionOutcome,
    CameraImage,
    GraspTarget,
    GroundTruth,
    Observation,
    Percept,
    ReleaseTarget,
)
from manipipe.plugins.perception.ariadne.config import AriadneConfig
from manipipe.plugins.perception.ariadne.perception import AriadnePerception
from manipipe.plugins.perception.ariadne.walk import (
    WalkParams,
    match_cables,
    partner_ends,
    spline_path,
    superpixels,
    walk_between,
)
from manipipe.plugins.perception.threshold.segmenter import ThresholdPerception
from manipipe.plugins.tasks.rope_reshape.scene import describe
from manipipe.plugins.tasks.rope_reshape.scene_config import RopeOnTableConfig

ROPE, OTHER = (40, 35, 30), (60, 30, 20)


def _camera(width: int, height: int) -> CameraModel:
    return CameraModel(width=width, height=height, fx=100.0, fy=100.0, cx=width / 2, cy=height / 2,
                       world_from_camera=np.eye(4))


def _world(camera: CameraModel, pixels: np.ndarray, depth: float = 1.0) -> np.ndarray:
    """World points 1 m in front of the identity camera that project onto ``pixels``."""
    x = (pixels[:, 0] - camera.cx) * depth / camera.fx
    y = (pixels[:, 1] - camera.cy) * depth / camera.fy
    return np.column_stack([x, y, np.full(len(pixels), depth)])


def _scene(curves: list[tuple[np.ndarray, tuple[int, int, int]]], *, size: tuple[int, int] = (240, 150),
           thickness: int = 7, seed: int = 0) -> tuple[Observation, np.ndarray, np.ndarray]:
    """A noisy, blotchy table with polyline cables; the first is the rope, whose mask and centre line come back."""
    width, height = size
    rng = np.random.default_rng(seed)
    blotches = cv2.resize(rng.normal(0.0, 25.0, (height // 10, width // 10, 3)), (width, height))
    table = np.clip(190.0 + blotches + rng.normal(0.0, 6.0, (height, width, 3)), 0, 255).astype(np.uint8)
    rope_mask = np.zeros((height, width), np.uint8)
    for index, (points, colour) in enumerate(curves):
        fixed = np.round(points * 4).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(table, [fixed], False, colour, thickness, cv2.LINE_AA, shift=2)
        if index == 0:
            cv2.polylines(rope_mask, [fixed], False, 1, thickness, cv2.LINE_AA, shift=2)
    camera = _camera(width, height)
    truth = GroundTruth(cable_vertices=_world(camera, curves[0][0]), cable_mask=rope_mask.astype(bool))
    observation = Observation(images={"top": CameraImage(rgb=table, camera=camera)}, ground_truth=truth)
    return observation, rope_mask.astype(bool), curves[0][0]


def _sine(t: np.ndarray, *, width: int = 240, height: int = 150) -> np.ndarray:
    return np.column_stack([0.1 * width + 0.8 * width * t, 0.5 * height + 0.3 * height * np.sin(2.0 * np.pi * t)])


def _perceive(observation: Observation, seed: int = 0, **params: Any) -> Percept:
    return AriadnePerception(params).perceive(observation, rng=np.random.default_rng(seed))


def _path_error(percept: Percept, centre: np.ndarray) -> float:
    assert percept.path is not None
    dense = np.vstack([np.linspace(a, b, 20, endpoint=False) for a, b in itertools.pairwise(centre)])
    return float(cKDTree(dense).query(percept.path)[0].mean())


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


def test_the_walk_follows_a_rope_from_end_to_end_on_a_blotchy_table() -> None:
    centre = _sine(np.linspace(0.0, 1.0, 200))
    observation, rope, _ = _scene([(centre, ROPE)])
    percept = _perceive(observation)
    assert percept.found, percept.reason
    assert percept.path is not None and percept.mask is not None and len(percept.path) == 64
    assert _path_error(percept, centre) < 1.5
    assert _iou(percept.mask, rope) > 0.8
    # ordered from end to end: the key points advance along the rope, starting at the raster-first end
    progress = cKDTree(centre).query(percept.path)[1]
    if progress[0] > progress[-1]:
        progress = progress[::-1]
    assert np.all(np.diff(progress) >= -2) and progress[-1] - progress[0] > 180
    assert (percept.path[0][1], percept.path[0][0]) <= (percept.path[-1][1], percept.path[-1][0])
    assert percept.features["walks_closed"] >= 1


@pytest.mark.parametrize("bands", [1, 3])
def test_at_a_crossing_the_walk_keeps_to_the_rope_between_its_true_end_points(bands: int) -> None:
    """Another cable crosses the rope: with the rope's own end points the walk goes straight through the crossing.

    Also when the walk accepts new colours (``bands: 3``): the turn onto the other cable decides.
    """
    centre = _sine(np.linspace(0.0, 1.0, 200))
    crossing = np.column_stack([np.full(100, 120.0) + np.linspace(-10, 10, 100), np.linspace(5.0, 145.0, 100)])
    observation, rope, _ = _scene([(centre, ROPE), (crossing, OTHER)], seed=1)
    percept = _perceive(observation, endpoints="ground_truth", bands=bands)
    assert percept.found, percept.reason
    assert percept.mask is not None
    assert _path_error(percept, centre) < 2.0
    on_other = cKDTree(crossing).query(percept.path)[0] < 3.0
    assert on_other.sum() <= 4  # only where the two cross
    assert _iou(percept.mask, rope) > 0.7


@pytest.mark.parametrize("kappa", [None, 4.0])
def test_a_rope_bent_sharply_is_walked_round_its_bend(kappa: float | None) -> None:
    """A V with a turn of about 100 deg at its apex: the default turn likelihood walks it end to end; kappa 4 (the
    earlier default) made every turn over 75 deg fall below min_likelihood, and the walk never closed."""
    corners = np.array([(30.0, 40.0), (120.0, 110.0), (140.0, 20.0)])
    lengths = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(corners, axis=0), axis=1))]
    along = np.linspace(0.0, lengths[-1], 200)
    centre = np.column_stack([np.interp(along, lengths, corners[:, 0]), np.interp(along, lengths, corners[:, 1])])
    observation, rope, _ = _scene([(centre, ROPE)], seed=1)
    percept = _perceive(observation, mask="threshold", endpoints="ground_truth",
                        **({} if kappa is None else {"kappa": kappa}))
    if kappa is None:
        assert percept.found, percept.reason
        assert _path_error(percept, centre) < 1.5
        assert percept.mask is not None and _iou(percept.mask, rope) > 0.7
    else:
        assert not percept.found and "no walk joined the end points" in percept.reason


def test_the_smoothed_path_stays_by_the_walk_where_a_nearly_interpolating_spline_swings_out() -> None:
    """28 walked centroids (from a MuJoCo episode) on which splprep's fit at the default smoothing passes its points
    and swings some 21,000 px out between them; the path must stay by the walk."""
    points = np.array([
        (213.47, 48.81), (210.57, 50.8), (205.7, 57.7), (201.01, 58.59), (194.92, 65.14), (192.24, 71.45),
        (187.95, 72.45), (181.97, 80.92), (174.42, 88.82), (173.0, 94.47), (165.68, 99.16), (160.67, 105.12),
        (151.75, 114.54), (152.5, 117.12), (145.42, 122.44), (138.84, 129.21), (131.81, 134.53), (124.57, 140.96),
        (119.7, 145.93), (112.68, 150.68), (104.57, 156.59), (98.1, 162.7), (91.92, 171.24), (90.91, 175.73),
        (85.07, 176.93), (77.44, 179.6), (69.41, 182.87), (67.35, 183.67),
    ])
    curve = spline_path(points, smoothing_px=1.0 / 3.0)
    assert np.array_equal(curve[0], points[0]) and np.array_equal(curve[-1], points[-1])
    dense = np.vstack([np.linspace(a, b, 20) for a, b in itertools.pairwise(points)])
    assert cKDTree(dense).query(curve)[0].max() < 5.0


def _two_cables() -> tuple[Observation, np.ndarray, np.ndarray, np.ndarray]:
    """The rope (a long sine) crossed by a shorter cable; every end point: the rope's two, then the cable's."""
    centre = _sine(np.linspace(0.0, 1.0, 200))
    short = np.column_stack([np.linspace(95.0, 150.0, 60), np.linspace(20.0, 135.0, 60)])
    observation, rope, _ = _scene([(centre, ROPE), (short, OTHER)], seed=2)
    ends = np.array([centre[0], centre[-1], short[0], short[-1]])
    return observation, rope, centre, ends


def test_end_points_of_several_cables_are_paired_by_walks_cable_by_cable() -> None:
    observation, _, _, ends = _two_cables()
    rgb = observation.image().rgb
    cables = np.asarray(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY) < 120)
    graph = superpixels(rgb, size_px=10.0, compactness=10.0, sigma=0.0, mask=cables, method="mask_slic")
    order = [2, 0, 3, 1]  # shuffled, as a detector's scores would order them
    pairs = partner_ends(graph, [ends[k] for k in order], WalkParams())
    found = {(order[i], order[j]) if order[i] < order[j] else (order[j], order[i]) for i, j in pairs}
    assert {(0, 1), (2, 3)} <= found  # each cable's two ends; a walk that turned at the crossing may add one
    assert len(found) <= 3


def test_end_points_are_matched_one_cable_per_pair() -> None:
    rope, cable = (0, 1, -0.5), (2, 3, -0.6)
    # a likelier walk that changed cables at a crossing would leave two ends unpaired: the cables win
    assert sorted(match_cables([rope, (0, 2, -0.3), cable])) == [0, 2]
    # two walks that changed cables against the two along them: the likelier pair of walks wins
    assert sorted(match_cables([rope, cable, (0, 2, -0.9), (1, 3, -0.9)])) == [0, 1]
    assert sorted(match_cables([rope, cable, (0, 2, -0.2), (1, 3, -0.2)])) == [2, 3]
    assert match_cables([]) == [] and match_cables([(4, 7, -1.0)]) == [0]
    with pytest.raises(ValueError, match="at most 16 end points"):
        match_cables([(2 * k, 2 * k + 1, -1.0) for k in range(9)])


@pytest.mark.parametrize(("choose", "rope_wins"), [("longest", True), ("matching", True), ("likeliest", None)])
def test_the_rope_among_the_cables_walked_is_the_longest(choose: str, rope_wins: bool | None,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    observation, rope, centre, ends = _two_cables()
    component = AriadnePerception({"mask": "threshold", "endpoints": "ground_truth", "choose": choose})
    monkeypatch.setattr(component, "_endpoint_candidates", lambda *args: [ends[k] for k in (3, 1, 2, 0)])
    percept = component.perceive(observation, rng=np.random.default_rng(0))
    assert percept.found, percept.reason
    assert percept.mask is not None
    on_rope = _path_error(percept, centre) < 2.0 and _iou(percept.mask, rope) > 0.7
    if rope_wins is not None:
        assert on_rope == rope_wins
    else:  # the likeliest walk is either cable's; whichever, it is one whole cable
        assert on_rope or _iou(percept.mask, rope) < 0.2


@pytest.mark.parametrize("feedback", ["grasps", "none"])
def test_a_grasp_that_caught_nothing_turns_the_walk_to_another_cable_and_one_that_held_turns_it_back(
        feedback: str, monkeypatch: pytest.MonkeyPatch) -> None:
    observation, rope, centre, ends = _two_cables()

    def component() -> AriadnePerception:
        made = AriadnePerception({"mask": "threshold", "endpoints": "ground_truth", "feedback": feedback})
        monkeypatch.setattr(made, "_endpoint_candidates", lambda *args: [ends[k] for k in (3, 1, 2, 0)])
        return made

    def on_rope(perception: AriadnePerception) -> bool:
        percept = perception.perceive(observation, rng=np.random.default_rng(0))
        assert percept.found and percept.mask is not None, percept.reason
        assert _iou(percept.mask, rope) > 0.7 or _iou(percept.mask, rope) < 0.2  # one whole cable or the other
        return _iou(percept.mask, rope) > 0.7

    def grasped(pixel: np.ndarray, *, release: np.ndarray | None = None) -> ActionOutcome:
        return ActionOutcome(grasp=GraspTarget(action=0, cell=(0, 0), pixel=pixel), release=ReleaseTarget(
            pixel=release), void_grasp=release is None, completed=release is not None)

    perception = component()
    assert on_rope(perception)  # the longest cable, as without feedback
    perception.observe_outcome(grasped(centre[30]))  # the gripper closed on the rope and caught nothing
    assert on_rope(perception) == (feedback == "none")
    missed = perception.memory_state()
    perception.observe_outcome(grasped(ends[2], release=centre[150]))  # a grasp that held was let go on the rope
    assert on_rope(perception)
    perception.observe_outcome(grasped(centre[175]))  # the rope has not moved since: this walk is not it
    assert on_rope(perception) == (feedback == "none")
    again = component()  # a memory put back gives the same choice
    again.load_memory_state(missed)
    assert on_rope(again) == (feedback == "none")
    again.begin_episode()  # a reset forgets
    assert on_rope(again) and again.memory_state() == {"void_px": [], "held_px": None, "grasps": 0}


@pytest.mark.parametrize("widen", ["all_pairs", "none"])
def test_when_the_grasps_rule_out_every_paired_walk_widening_walks_the_other_pairs(
        widen: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The pairing walked only the short cable (as where the detector's greedy pairing misses the rope's two ends);
    after void grasps at both of its ends, widen: all_pairs walks every other pair and finds the rope."""
    from manipipe.plugins.perception.ariadne import perception as module

    observation, rope, _, ends = _two_cables()
    short = np.column_stack([np.linspace(95.0, 150.0, 60), np.linspace(20.0, 135.0, 60)])
    perception = AriadnePerception({"mask": "threshold", "endpoints": "ground_truth", "widen": widen})
    monkeypatch.setattr(perception, "_endpoint_candidates", lambda *args: [ends[k] for k in (3, 1, 2, 0)])
    monkeypatch.setattr(module, "partner_ends", lambda graph, found, params: [(0, 2)])  # the short cable's ends

    def rope_iou() -> float:
        percept = perception.perceive(observation, rng=np.random.default_rng(0))
        assert percept.found and percept.mask is not None, percept.reason
        return _iou(percept.mask, rope)

    assert rope_iou() < 0.2  # no grasp yet: the one cable walked, whatever widen says
    for pixel in (short[5], short[-5]):  # the gripper closed at both of its ends and caught nothing
        perception.observe_outcome(ActionOutcome(grasp=GraspTarget(action=0, cell=(0, 0), pixel=pixel),
                                                 release=ReleaseTarget(pixel=None), void_grasp=True, completed=False))
    if widen == "all_pairs":
        assert rope_iou() > 0.7
    else:
        assert rope_iou() < 0.2


def _moved_rope(shift: float) -> tuple[Observation, np.ndarray, np.ndarray]:
    """A short rope crossing a longer cable (a sine), the rope shifted right by ``shift`` px; every end point."""
    rope = np.column_stack([np.linspace(80.0 + shift, 130.0 + shift, 60), np.linspace(20.0, 135.0, 60)])
    cable = _sine(np.linspace(0.0, 1.0, 200))
    observation, mask, _ = _scene([(rope, ROPE), (cable, OTHER)], seed=2)  # the same table: only the rope moved
    return observation, mask, np.array([rope[0], rope[-1], cable[0], cable[-1]])


@pytest.mark.parametrize("motion", ["difference", "none"])
def test_after_a_grasp_that_held_the_walk_where_the_image_changed_is_the_rope(
        motion: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Nothing but the rope moves: a grasp that held moved it, so the walk over what changed since is the rope,
    though the other cable is longer (``choose: longest``); without ``motion`` the longer cable wins."""
    before, _, ends_before = _moved_rope(0.0)
    after, rope, ends_after = _moved_rope(25.0)
    ends = {"now": ends_before}

    def component() -> AriadnePerception:
        made = AriadnePerception({"mask": "threshold", "endpoints": "ground_truth", "feedback": "none",
                                  "motion": motion})
        monkeypatch.setattr(made, "_endpoint_candidates", lambda *args: [ends["now"][k] for k in (3, 1, 2, 0)])
        return made

    def rope_iou(perception: AriadnePerception, observation: Observation) -> float:
        percept = perception.perceive(observation, rng=np.random.default_rng(0))
        assert percept.found and percept.mask is not None, percept.reason
        return _iou(percept.mask, rope)

    perception = component()
    perception.perceive(before, rng=np.random.default_rng(0))  # the image before the grasp
    perception.observe_outcome(ActionOutcome(grasp=GraspTarget(action=0, cell=(0, 0), pixel=ends_before[0]),
                                             release=ReleaseTarget(pixel=ends_after[0]), completed=True))
    ends["now"] = ends_after
    chosen = rope_iou(perception, after)
    assert chosen > 0.7 if motion == "difference" else chosen < 0.2
    memory = perception.memory_state()  # plain data: a fresh component given it chooses the same
    again = component()
    again.load_memory_state(memory)
    assert (rope_iou(again, after) > 0.7) == (motion == "difference")
    again.begin_episode()  # a reset forgets the images: the longer cable again
    assert rope_iou(again, after) < 0.2


def test_bad_motion_params_are_one_clear_line(refused_params) -> None:
    assert re.search(r"motion.*none.*difference", refused_params("perception", "ariadne", {"motion": "optical"}))
    assert "motion_threshold" in refused_params("perception", "ariadne", {"motion_threshold": 0.0})


@pytest.mark.parametrize("known", ["rope", "cable"])
def test_a_known_rope_length_chooses_the_cable_of_that_length(known: str, monkeypatch: pytest.MonkeyPatch) -> None:
    observation, rope, centre, ends = _two_cables()
    short = np.column_stack([np.linspace(95.0, 150.0, 60), np.linspace(20.0, 135.0, 60)])
    lengths = {name: float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())
               for name, line in (("rope", centre), ("cable", short))}
    assert lengths["cable"] < 0.6 * lengths["rope"]
    component = AriadnePerception({"mask": "threshold", "endpoints": "ground_truth", "choose": "length",
                                   "rope_length_px": lengths[known]})
    monkeypatch.setattr(component, "_endpoint_candidates", lambda *args: [ends[k] for k in (3, 1, 2, 0)])
    percept = component.perceive(observation, rng=np.random.default_rng(0))
    assert percept.found and percept.mask is not None, percept.reason
    assert (_iou(percept.mask, rope) > 0.7) == (known == "rope")
    assert abs(float(percept.features["length_px"]) - lengths[known]) < 0.15 * lengths[known]


def test_a_rope_length_in_metres_is_measured_through_the_camera_on_the_work_plane() -> None:
    import dataclasses

    observation, _, _, _ = _two_cables()
    plane = dataclasses.replace(observation, table_height=2.0)  # 2 m in front of the camera: fx / 2 px per metre
    component = AriadnePerception({"mask": "threshold", "endpoints": "ground_truth", "choose": "length",
                                   "rope_length_m": 0.5})
    assert component._rope_length_px(plane) == pytest.approx(0.5 * 100.0 / 2.0, rel=1e-6)


def test_choose_length_needs_the_rope_length_once() -> None:
    with pytest.raises(ValueError, match="choose: length needs the rope's length"):
        AriadnePerception({"choose": "length"})
    with pytest.raises(ValueError, match="one of them"):
        AriadnePerception({"choose": "length", "rope_length_m": 0.5, "rope_length_px": 300.0})


def _broken(gap: tuple[float, float], seed: int) -> Observation:
    """The sine rope with the part between ``gap`` (curve parameters) hidden; the ground truth is the whole rope."""
    t = np.linspace(0.0, 1.0, 200)
    centre = _sine(t)
    observation, _, _ = _scene([(centre[t < gap[0]], ROPE), (centre[t > gap[1]], ROPE)], seed=seed)
    truth = observation.ground_truth
    assert truth is not None
    return Observation(images=observation.images, ground_truth=GroundTruth(
        cable_vertices=_world(observation.image().camera, centre), cable_mask=truth.cable_mask))


def test_a_rope_broken_by_a_wide_gap_is_not_found_with_a_reason() -> None:
    percept = _perceive(_broken((0.4, 0.65), seed=2), endpoints="ground_truth")
    assert not percept.found
    assert "no walk joined the end points" in percept.reason


def test_a_short_gap_where_something_hides_the_rope_is_crossed() -> None:
    """A superpixel within gap_px (default: three superpixel sides) is a candidate even when it does not touch."""
    observation = _broken((0.48, 0.53), seed=2)
    assert _perceive(observation, endpoints="ground_truth").found
    crossed_only_by_touching = _perceive(observation, endpoints="ground_truth", gap_px=0.0)
    assert not crossed_only_by_touching.found and "no walk joined" in crossed_only_by_touching.reason


def test_the_original_ariadne_without_a_mask_walks_superpixels_of_the_whole_image() -> None:
    centre = _sine(np.linspace(0.0, 1.0, 200))
    observation, rope, _ = _scene([(centre, ROPE)], seed=3)
    percept = _perceive(observation, mask="none", endpoints="ground_truth", superpixel_px=8.0)
    assert percept.found, percept.reason
    assert percept.mask is not None
    assert _path_error(percept, centre) < 3.0
    assert (percept.mask & rope).sum() > 0.8 * rope.sum()  # the walked superpixels cover the rope


def test_same_seed_same_walks_and_other_seeds_still_find_the_rope() -> None:
    centre = _sine(np.linspace(0.0, 1.0, 200))
    observation, _, _ = _scene([(centre, ROPE)], seed=4)
    first, again = _perceive(observation, seed=5), _perceive(observation, seed=5)
    assert first.path is not None and again.path is not None
    np.testing.assert_array_equal(first.path, again.path)
    for seed in (6, 7):
        assert _path_error(_perceive(observation, seed=seed), centre) < 1.5


def _chain_graph() -> Any:
    """The superpixels of a straight 4 px rope across a 64x20 image: a chain from x = 2 to x = 62."""
    rgb = np.full((20, 64, 3), 200, np.uint8)
    rgb[8:12, 2:62] = ROPE
    mask = np.zeros((20, 64), bool)
    mask[8:12, 2:62] = True
    return superpixels(rgb, size_px=6.0, compactness=10.0, sigma=0.0, mask=mask, method="mask_slic")


def test_walk_between_the_ends_of_a_chain_of_superpixels_visits_them_in_order() -> None:
    graph = _chain_graph()
    assert graph.count >= 8
    result = walk_between(graph, np.array([2.5, 10.0]), np.array([61.5, 10.0]), WalkParams(walks=2),
                          rng=np.random.default_rng(0))
    assert result.best is not None and result.best.closed
    xs = graph.centroids[list(result.best.nodes), 0]
    assert np.all(np.diff(xs) > 0)  # left to right, one superpixel after the next
    assert len(result.best.nodes) >= graph.count - 2


def test_the_sampled_walks_run_only_while_the_greedy_walks_disagree() -> None:
    graph = _chain_graph()
    ends = (np.array([2.5, 10.0]), np.array([61.5, 10.0]))
    settled = walk_between(graph, *ends, WalkParams(walks=8), rng=np.random.default_rng(0))
    assert len(settled.walks) == 2 and settled.best is not None  # both greedy walks closed along the one chain
    always = walk_between(graph, *ends, WalkParams(walks=8, greedy_agreement=1.01), rng=np.random.default_rng(0))
    assert len(always.walks) == 8 and always.best is not None
    assert set(always.best.nodes) == set(settled.best.nodes)
    blocked = walk_between(graph, ends[0], np.array([61.5, 1.0]), WalkParams(walks=8, max_nodes=3),
                           rng=np.random.default_rng(0))
    assert len(blocked.walks) == 8 and blocked.best is None  # no greedy walk closed: every sampled walk is tried


def test_on_a_mujoco_render_the_path_follows_the_projected_rope() -> None:
    pytest.importorskip("mujoco")
    from manipipe.plugins.simulators.mujoco.simulator import MujocoSimulator

    scene = RopeOnTableConfig.model_validate({"rope": {"segments": 10}, "camera": {"width": 160, "height": 100},
                                              "appearance": {"table": "textured", "texture_size": 32},
                                              "settle": {"max_time": 1.0}})
    simulator = MujocoSimulator({})
    try:
        live = simulator.create_scene(describe(scene, seed=0), seed=0)
        observation = live.observe()
    finally:
        simulator.close()
    truth = observation.ground_truth
    assert truth is not None and truth.cable_vertices is not None and truth.cable_mask is not None
    percept = _perceive(observation, endpoints="ground_truth")
    assert percept.found, percept.reason
    assert percept.mask is not None
    projected = observation.image().camera.project(truth.cable_vertices)
    assert _path_error(percept, projected) < 2.0
    # the mask is the threshold mask's pixels along the walk: all of the rope it shows, nothing else
    threshold = ThresholdPerception(AriadneConfig().threshold).perceive(observation, rng=np.random.default_rng(0))
    assert threshold.mask is not None
    assert not (percept.mask & ~threshold.mask).any()
    shown = truth.cable_mask & threshold.mask
    assert (percept.mask & shown).sum() >= 0.95 * shown.sum()


def _mujoco_render(params: dict[str, Any], *, scene_seed: int, reset_seed: int) -> Observation:
    """A MuJoCo observation of the rope scene ``params`` (1 s settles), reset with ``reset_seed``."""
    pytest.importorskip("mujoco")
    from manipipe.plugins.simulators.mujoco.simulator import MujocoSimulator

    scene = RopeOnTableConfig.model_validate({**params, "settle": {"max_time": 1.0}})
    simulator = MujocoSimulator({})
    try:
        return simulator.create_scene(describe(scene, seed=scene_seed), seed=scene_seed).reset(seed=reset_seed)
    finally:
        simulator.close()


def test_a_banded_rope_is_walked_when_the_walk_knows_ropes_show_several_colours() -> None:
    """A red-white-black rope in MuJoCo under the simulator's cable mask: one colour (Ariadne's) stops at the first
    band; ``bands: 3`` walks it end to end."""
    observation = _mujoco_render({
        "rope": {"segments": 20, "pattern": [[0.9, 0.1, 0.1], [0.95, 0.95, 0.95]], "pattern_length": 0.04},
        "camera": {"width": 160, "height": 100}, "appearance": {"table": "textured", "texture_size": 32}},
        scene_seed=0, reset_seed=3)
    truth = observation.ground_truth
    assert truth is not None and truth.cable_vertices is not None and truth.cable_mask is not None
    one_colour = _perceive(observation, endpoints="ground_truth", mask="ground_truth")
    assert not one_colour.found and "no walk joined the end points" in one_colour.reason
    banded = _perceive(observation, endpoints="ground_truth", mask="ground_truth", bands=3)
    assert banded.found, banded.reason
    assert banded.mask is not None
    assert _path_error(banded, observation.image().camera.project(truth.cable_vertices)) < 1.5
    assert _iou(banded.mask, truth.cable_mask) > 0.85


def test_a_large_image_is_walked_on_a_smaller_copy_and_mapped_back() -> None:
    """A 480x300 render: the walk runs where the rope is 4 px wide, the path and mask come back at full size."""
    observation = _mujoco_render({"rope": {"segments": 10}, "camera": {"width": 480, "height": 300},
                                  "appearance": {"table": "hard", "texture_size": 64, "cables": 2}},
                                 scene_seed=1, reset_seed=1)
    truth = observation.ground_truth
    assert truth is not None and truth.cable_vertices is not None and truth.cable_mask is not None
    projected = observation.image().camera.project(truth.cable_vertices)
    small = _perceive(observation, endpoints="ground_truth", mask="ground_truth", bands=3)
    full = _perceive(observation, endpoints="ground_truth", mask="ground_truth", bands=3, working_width_px=0)
    assert small.found and full.found, (small.reason, full.reason)
    assert small.mask is not None and small.mask.shape == truth.cable_mask.shape
    assert float(small.features["scale"]) < 0.8 and float(full.features["scale"]) == 1.0
    assert _path_error(small, projected) < 1.5 and _path_error(full, projected) < 1.5
    assert _iou(small.mask, truth.cable_mask) > 0.85


def test_inconsistent_params_are_refused_with_the_reason() -> None:
    with pytest.raises(ValidationError, match="mask_skeleton needs a rope mask"):
        AriadneConfig.model_validate({"mask": "none"})
    with pytest.raises(ValidationError, match="not ground_truth"):
        AriadneConfig.model_validate({"mask": "ground_truth"})
    with pytest.raises(ValidationError, match="mask_slic needs a mask"):
        AriadneConfig.model_validate({"mask": "none", "endpoints": "ground_truth", "superpixels": "mask_slic"})
    with pytest.raises(ValidationError, match="walks"):
        AriadneConfig.model_validate({"walks": 0})
    with pytest.raises(ValidationError, match="choose: matching walks every pair of at most 12 candidates"):
        AriadneConfig.model_validate({"choose": "matching", "candidates": 20})


def test_bad_feedback_params_are_one_clear_line(refused_params) -> None:
    assert re.search(r"feedback.*grasps.*none", refused_params("perception", "ariadne", {"feedback": "always"}))
    assert "feedback_radius_px" in refused_params("perception", "ariadne", {"feedback_radius_px": 0.0})
    assert re.search(r"widen.*none.*all_pairs", refused_params("perception", "ariadne", {"widen": "always"}))


def test_the_detector_keeps_as_many_candidates_as_the_walks_pair() -> None:
    learned = {"mask": "learned", "endpoints": "detector"}
    ariadne = AriadnePerception({**learned, "candidates": 10})
    assert ariadne._detector.config.top_k == 10  # the detector's own default keeps 6
    assert AriadnePerception({**learned, "candidates": 4, "detector": {"top_k": 8}})._detector.config.top_k == 8


def test_without_ground_truth_the_true_end_points_are_not_found_with_a_reason() -> None:
    centre = _sine(np.linspace(0.0, 1.0, 200))
    observation, _, _ = _scene([(centre, ROPE)])
    bare = Observation(images=observation.images)
    percept = _perceive(bare, endpoints="ground_truth")
    assert not percept.found and "ground_truth needs the simulator's rope vertices" in percept.reason
