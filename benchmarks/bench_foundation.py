"""The foundation's hot paths, each next to a plain baseline that does the same work without manipipe.

Groups (one report table each):

* ``spatial_grid``: :func:`manipipe.plugins.tasks.rope_reshape.dlo.grid.spatial_grid` vs. a numpy reshape-mean;
* ``threshold_perception``: the ``threshold`` plugin's ``perceive`` vs. a plain OpenCV script
  (Otsu + morphology + largest component + skimage skeleton, no key-point ordering);
* ``grid_path``: the ``grid_path`` representation's ``represent`` on a 960x600 percept;
* ``q_learning``: tabular ``q_learning`` ``learn`` calls vs. a dict-of-numpy-arrays update;
* ``spec_and_plugins``: ``load_spec`` of an example spec and ``load_plugins`` discovery.

Inputs are synthetic and seeded: a dark, anti-aliased rope drawn with ``cv2.polylines`` on a light,
unevenly lit, noisy table, seen by the overhead camera of the contract kit (0.8 m above the table).
Every baseline's setup checks that it computes what the manipipe code computes on the same input.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from skimage.morphology import skeletonize

from benchmarks.common import Benchmark, Prepared, benchmark_with_baseline
from benchmarks.plain_rope_script import ellipse_kernel, otsu_rope_mask, reshape_mean_grid
from manipipe.core.camera import CameraModel
from manipipe.core.spaces import DiscreteSpace
from manipipe.core.spec import load_spec
from manipipe.core.types import CameraImage, GroundTruth, Observation, Percept, ShapeGoal, Transition
from manipipe.plugins.learners.tabular.q_learning import QLearningPolicy
from manipipe.plugins.perception.threshold.segmenter import ThresholdPerception
from manipipe.plugins.tasks.rope_reshape.contract_examples import example_rope_state
from manipipe.plugins.tasks.rope_reshape.dlo.grid import spatial_grid
from manipipe.plugins.tasks.rope_reshape.representation import GridPathRepresentation
from manipipe.plugins.tasks.rope_reshape.state import RopeState
from manipipe.registry import load_plugins

PACKAGES = ("opencv-python-headless", "scikit-image", "pydantic", "PyYAML", "pluggy")
"""Distributions whose versions the runner records for this module."""

ROOT = Path(__file__).resolve().parents[1]
SPEC_FILE = ROOT / "examples" / "dlo_reshape_q_learning.yaml"

SIZES: tuple[tuple[int, int], ...] = ((960, 600), (320, 200))
"""Image sizes ``(width, height)``: the paper's camera and a small one; both divide into the 10x16 grid."""
ROWS, COLS = 10, 16
GRID_THRESHOLD = 0.1
CAMERA_HEIGHT_M = 0.8
FOVY_DEG = 34.0
ROPE_DIAMETER_M = 0.012
ROPE_LENGTH_M = 0.46
ROPE_POINTS = 96

Q_STATES = 128
"""RopeStates drawn for the Q-learning benchmarks (a few collide; the info says how many are distinct)."""
Q_TRANSITIONS = 1000
"""Transitions per timed invocation (``batch``)."""
Q_ALPHA, Q_GAMMA = 0.1, 0.9


# --------------------------------------------------------------------------------------------- inputs


@dataclass(frozen=True)
class SyntheticRope:
    """A rendered rope scene.

    Attributes:
        observation: one ``"top"`` RGB frame, with the drawn mask as ground truth.
        mask: ``(H, W)`` bool mask of the pixels the rope was drawn on (no anti-aliasing).
        path_px: ``(N, 2)`` pixel key points the rope was drawn through.
        world: ``(N, 3)`` rope points on the table plane (metres).
        thickness_px: the drawn rope width in pixels.
    """

    observation: Observation
    mask: NDArray[np.bool_]
    path_px: NDArray[np.float64]
    world: NDArray[np.float64]
    thickness_px: int


def bench_camera(width: int, height: int) -> CameraModel:
    """The overhead camera of the benchmarks (and of the contract kit), 0.8 m above the table."""
    return CameraModel.look_at(eye=(0.0, 0.0, CAMERA_HEIGHT_M), target=(0.0, 0.0, 0.0), width=width,
                               height=height, fovy_deg=FOVY_DEG)


def rope_thickness_px(height: int) -> int:
    """The drawn rope width: ``ROPE_DIAMETER_M`` at the camera's scale on the table, at least 3 px."""
    return max(3, round(bench_camera(16, height).fy * ROPE_DIAMETER_M / CAMERA_HEIGHT_M))


def rope_world(rng: np.random.Generator, n: int = ROPE_POINTS) -> NDArray[np.float64]:
    """A smooth S-curved rope on the table (no self-crossing), ``(n, 3)`` metres, inside the camera's view."""
    t = np.linspace(-0.5, 0.5, n)
    amplitude = rng.uniform(0.05, 0.09)
    phase = rng.uniform(0.0, 2.0 * np.pi)
    x = ROPE_LENGTH_M * t
    y = amplitude * np.sin(1.6 * np.pi * t + phase) + rng.uniform(-0.02, 0.02)
    return np.column_stack([x, y, np.zeros(n)])


def synthetic_rope(rng: np.random.Generator, *, width: int, height: int) -> SyntheticRope:
    """Draw a dark rope with ``cv2.polylines`` on a light, unevenly lit, noisy table.

    Args:
        rng: the generator of the rope's shape and of the noise.
        width: image width in pixels.
        height: image height in pixels.

    Returns:
        The scene; the rope is ``ROPE_DIAMETER_M`` wide at the camera's scale (at least 3 px).
    """
    camera = bench_camera(width, height)
    world = rope_world(rng)
    path_px = camera.project(world)
    thickness = rope_thickness_px(height)
    # the table: light, brighter towards one corner, before per-pixel sensor noise
    ramp = np.add.outer(np.linspace(0.0, 1.0, height), np.linspace(0.0, 1.0, width)) / 2.0
    table = np.repeat((200.0 + 25.0 * ramp)[:, :, None], 3, axis=2)
    rgb = np.ascontiguousarray(table.astype(np.uint8))
    points = np.round(path_px * 16.0).astype(np.int32).reshape(-1, 1, 2)  # 4 fractional bits (shift=4)
    cv2.polylines(rgb, [points], isClosed=False, color=(45, 38, 32), thickness=thickness,
                  lineType=cv2.LINE_AA, shift=4)
    noisy = rgb.astype(np.float64) + rng.normal(0.0, 6.0, size=rgb.shape)
    rgb = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
    drawn = np.zeros((height, width), dtype=np.uint8)
    cv2.polylines(drawn, [points], isClosed=False, color=1, thickness=thickness, lineType=cv2.LINE_8, shift=4)
    mask = drawn.astype(bool)
    observation = Observation(
        images={"top": CameraImage(rgb=rgb, camera=camera)},
        ground_truth=GroundTruth(cable_vertices=world, cable_mask=mask),
        table_height=0.0,
    )
    return SyntheticRope(observation=observation, mask=mask, path_px=path_px, world=world, thickness_px=thickness)


def target_goal(rng: np.random.Generator, name: str = "bench_target") -> ShapeGoal:
    """A target shape: another S-curve, mirrored and shifted, as table-plane key points."""
    points = rope_world(rng)[:, :2] * np.array([1.0, -1.0]) + np.array([0.0, 0.03])
    return ShapeGoal(name=name, points=points, family="bench")


def _size_params(width: int, height: int) -> dict[str, int]:
    return {"width": width, "height": height, "rows": ROWS, "cols": COLS}


# --------------------------------------------------------------------------------------- spatial grid


def _grid_setup(width: int, height: int, *, baseline: bool) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        mask = synthetic_rope(rng, width=width, height=height).mask
        expected = spatial_grid(mask, rows=ROWS, cols=COLS, threshold=GRID_THRESHOLD)
        got = reshape_mean_grid(mask, ROWS, COLS, GRID_THRESHOLD)
        if not np.array_equal(expected, got):
            raise RuntimeError("the reshape-mean baseline disagrees with spatial_grid")
        info = {"mask_px": int(mask.sum()), "occupied_cells": int(expected.sum())}
        if baseline:
            return Prepared(lambda: reshape_mean_grid(mask, ROWS, COLS, GRID_THRESHOLD), info)
        return Prepared(lambda: spatial_grid(mask, rows=ROWS, cols=COLS, threshold=GRID_THRESHOLD), info)

    return setup


def _grid_benchmarks() -> list[Benchmark]:
    out = []
    for width, height in SIZES:
        tag = f"{width}x{height}"
        params = {**_size_params(width, height), "threshold": GRID_THRESHOLD}
        out += benchmark_with_baseline(
            name=f"spatial_grid_{tag}", baseline_name=f"numpy_reshape_mean_{tag}", group="spatial_grid",
            setup=_grid_setup(width, height, baseline=False), baseline_setup=_grid_setup(width, height, baseline=True),
            description="spatial_grid(mask) on a bool rope mask: validation, exact window edges, integer reduceat",
            baseline_description="baseline: mask.reshape(rows, h/rows, cols, w/cols).mean(axis=(1, 3)) >= threshold",
            params=params, throughput_items=float(width * height), throughput_unit="px/s",
        )
    return out


# ----------------------------------------------------------------------------------------- perception


def opencv_rope_script(rgb: NDArray[np.uint8], open_kernel: NDArray[np.uint8],
                       close_kernel: NDArray[np.uint8]) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Plain baseline of the threshold plugin: the same segmentation and skeleton, without ordering.

    Gray, 3x3 Gaussian blur, inverse Otsu (dark rope), 3 px opening, 5 px closing, the largest
    8-connected component, ``skimage.morphology.skeletonize``. No validation, no contrast checks,
    no distance transform, no skeleton walk, smoothing or resampling.

    Returns:
        The rope mask and its skeleton.
    """
    mask = otsu_rope_mask(rgb, blur=3, open_kernel=open_kernel, close_kernel=close_kernel)
    return mask, np.asarray(skeletonize(mask), dtype=np.bool_)  # type: ignore[no-untyped-call]


def _perceive_setup(width: int, height: int, *, baseline: bool) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        scene = synthetic_rope(rng, width=width, height=height)
        observation = scene.observation
        rgb = observation.image().rgb
        perception = ThresholdPerception({})
        percept_rng = np.random.default_rng(0)
        percept = perception.perceive(observation, rng=percept_rng)
        if not percept.found or percept.mask is None or percept.path is None:
            raise RuntimeError(f"the threshold plugin found no rope in the synthetic image: {percept.reason}")
        open_k = ellipse_kernel(perception.config.open_kernel)
        close_k = ellipse_kernel(perception.config.close_kernel)
        mask, skeleton = opencv_rope_script(rgb, open_k, close_k)
        if not np.array_equal(mask, percept.mask):
            raise RuntimeError("the OpenCV baseline's mask differs from the plugin's")
        drawn = scene.mask
        iou = float((drawn & mask).sum() / (drawn | mask).sum())
        info = {"rope_px": int(mask.sum()), "skeleton_px": int(skeleton.sum()), "iou_vs_drawn": round(iou, 4),
                "keypoints": len(percept.path), "free_ends": percept.features.get("free_ends")}
        if baseline:
            return Prepared(lambda: opencv_rope_script(rgb, open_k, close_k), info)
        return Prepared(lambda: perception.perceive(observation, rng=percept_rng), info)

    return setup


def _perception_benchmarks() -> list[Benchmark]:
    out = []
    for width, height in SIZES:
        tag = f"{width}x{height}"
        params = {"width": width, "height": height, "rope_px": rope_thickness_px(height)}
        out += benchmark_with_baseline(
            name=f"threshold_perceive_{tag}", baseline_name=f"opencv_otsu_skeleton_{tag}",
            group="threshold_perception", setup=_perceive_setup(width, height, baseline=False),
            baseline_setup=_perceive_setup(width, height, baseline=True),
            description="ThresholdPerception({}).perceive(): checks, mask, skeleton walk, end fitting, "
                        "64 resampled key points",
            baseline_description="baseline: plain OpenCV Otsu + open/close + largest component + skimage "
                                 "skeletonize, no ordering",
            params={**params, "config": "defaults"}, baseline_params=params, throughput_items=1.0,
            throughput_unit="frames/s",
        )
    return out


# -------------------------------------------------------------------------------------- representation


def _represent_setup(width: int, height: int, *, new_goal: bool) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        observation = synthetic_rope(rng, width=width, height=height).observation
        percept: Percept = ThresholdPerception({}).perceive(observation, rng=np.random.default_rng(0))
        if not percept.found:
            raise RuntimeError(f"no percept to represent: {percept.reason}")
        goal = target_goal(rng)
        representation = GridPathRepresentation({})
        state = representation.represent(percept, goal=goal, observation=observation)
        if not isinstance(state, RopeState):
            raise RuntimeError(f"grid_path returned a {type(state).__name__}, expected a RopeState")
        info = {"overlap": round(state.overlap, 4), "current_cells": int(state.current_grid.sum()),
                "target_cells": int(state.target_grid.sum())}
        if not new_goal:
            return Prepared(lambda: representation.represent(percept, goal=goal, observation=observation), info)
        calls = itertools.count(1)

        def represent_new_goal() -> object:
            # a new name and new points (shifted by i nanometres) miss a target cache keyed by either
            i = next(calls)
            fresh = ShapeGoal(name=f"bench_target_{i}", points=goal.points + i * 1e-9, family=goal.family)
            return representation.represent(percept, goal=fresh, observation=observation)

        return Prepared(represent_new_goal, info)

    return setup


_REPRESENT_VARIANTS = (
    ("grid_path_represent", False, "cached",
     "represent(percept, goal): current grid, path orientation, state checks; the goal's target view is cached "
     "(every step but the first on a target)"),
    ("grid_path_represent_new_goal", True, "new every call",
     "represent() with a goal not seen before: also projects, rasterises and grids the target (the first step "
     "after a target change)"),
)
"""Per ``grid_path`` benchmark: name prefix, whether every call brings a new goal, the target param, description."""


def _representation_benchmarks() -> list[Benchmark]:
    width, height = SIZES[0]
    tag = f"{width}x{height}"
    params = {**_size_params(width, height), "keypoints": 64}
    return [
        Benchmark(name=f"{prefix}_{tag}", group="grid_path", setup=_represent_setup(width, height, new_goal=new_goal),
                  params={**params, "target": target}, throughput_items=1.0, throughput_unit="states/s",
                  description=description)
        for prefix, new_goal, target, description in _REPRESENT_VARIANTS
    ]


# ------------------------------------------------------------------------------------------ q-learning


def _transitions(rng: np.random.Generator) -> tuple[list[Transition], list[RopeState]]:
    """``Q_TRANSITIONS`` transitions between ``Q_STATES`` example RopeStates, random actions and rewards."""
    states = [example_rope_state(rng, rows=ROWS, cols=COLS) for _ in range(Q_STATES)]
    n_actions = ROWS * COLS
    transitions = []
    for _ in range(Q_TRANSITIONS):
        s, s2 = (states[int(i)] for i in rng.integers(Q_STATES, size=2))
        transitions.append(Transition(state=s, action=int(rng.integers(n_actions)), reward=float(rng.uniform(-1, 10)),
                                      next_state=s2, terminated=bool(rng.random() < 1 / 15)))
    return transitions, states


def dict_q_update(table: dict[bytes, NDArray[np.float64]], transitions: list[Transition], n_actions: int,
                  alpha: float = Q_ALPHA, gamma: float = Q_GAMMA) -> None:
    """Plain baseline of Q-learning: a dict from ``values.tobytes()`` to a numpy row, one TD update each."""
    for t in transitions:
        key = t.state.values.tobytes()
        row = table.get(key)
        if row is None:
            row = table[key] = np.zeros(n_actions)
        target = t.reward
        if not t.terminated:
            following = table.get(t.next_state.values.tobytes())
            target += gamma * (0.0 if following is None else float(following.max()))
        row[t.action] += alpha * (target - row[t.action])


def _q_setup(*, baseline: bool) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        transitions, states = _transitions(rng)
        space = DiscreteSpace.grid(ROWS, COLS)
        config = {"alpha": Q_ALPHA, "gamma": Q_GAMMA}
        # check: one pass from empty tables gives the same Q-values
        check_policy = QLearningPolicy(config, action_space=space)
        for t in transitions:
            check_policy.learn(t)
        check_table: dict[bytes, NDArray[np.float64]] = {}
        dict_q_update(check_table, transitions, space.n)
        for s in states:
            plain = check_table.get(s.values.tobytes(), np.zeros(space.n))
            if not np.allclose(check_policy.q_values(s), plain, rtol=1e-12, atol=1e-12):
                raise RuntimeError("the dict baseline's Q-values differ from QLearningPolicy's")
        info = {"distinct_states": len(check_policy.table), "transitions_per_call": len(transitions)}
        if baseline:
            table: dict[bytes, NDArray[np.float64]] = {}
            return Prepared(lambda: dict_q_update(table, transitions, space.n), info)
        policy = QLearningPolicy(config, action_space=space)

        def learn_all() -> None:
            for t in transitions:
                policy.learn(t)

        return Prepared(learn_all, info)

    return setup


def _q_benchmarks() -> list[Benchmark]:
    params = {"rows": ROWS, "cols": COLS, "states": Q_STATES, "transitions": Q_TRANSITIONS, "alpha": Q_ALPHA,
              "gamma": Q_GAMMA}
    return benchmark_with_baseline(
        name="q_learning_learn", baseline_name="dict_q_update", group="q_learning", setup=_q_setup(baseline=False),
        baseline_setup=_q_setup(baseline=True),
        description="QLearningPolicy.learn(Transition) on RopeState grids: checks, BLAKE2b state keys, "
                    "TD update, epsilon schedule",
        baseline_description="baseline: dict[values.tobytes()] -> numpy row of Q-values, the same TD update",
        params=params, batch=Q_TRANSITIONS, throughput_items=1.0, throughput_unit="updates/s",
    )


# ------------------------------------------------------------------------------------ spec and plugins


def _spec_setup(rng: np.random.Generator) -> Prepared:
    del rng  # deterministic
    resolved = load_spec(SPEC_FILE)  # also warms the process's plugin registry, as in the CLI
    return Prepared(lambda: load_spec(SPEC_FILE), {"sections": sorted(resolved.configs)})


def _plugins_setup(rng: np.random.Generator) -> Prepared:
    del rng  # deterministic
    loaded = load_plugins()
    info = {"components": len(loaded.registry.entries()), "failures": len(loaded.failures)}
    return Prepared(load_plugins, info)


def _spec_benchmarks() -> list[Benchmark]:
    return [
        Benchmark(
            name="load_spec_q_learning", group="spec_and_plugins", setup=_spec_setup,
            params={"spec": SPEC_FILE.relative_to(ROOT).as_posix()},
            description="load_spec(): YAML with source positions, pydantic spec model, every plugin's Config "
                        "(plugin registry already loaded)",
        ),
        Benchmark(
            name="load_plugins", group="spec_and_plugins", setup=_plugins_setup,
            params={"entry_point_group": "manipipe"},
            description="load_plugins(): entry-point scan, pluggy registration, a fresh registry "
                        "(plugin modules already imported)",
        ),
    ]


def benchmarks() -> list[Benchmark]:
    """Every benchmark of this module, grouped, each baseline right after what it is compared with."""
    return [*_grid_benchmarks(), *_perception_benchmarks(), *_representation_benchmarks(), *_q_benchmarks(),
            *_spec_benchmarks()]
