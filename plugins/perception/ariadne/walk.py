"""Ariadne's walk on the superpixel graph (De Gregorio, Palli, Di Stefano: "Let's take a Walk on Superpixels Graphs").

The image is over-segmented into SLIC superpixels; their region adjacency graph (RAG) links
superpixels that touch, plus (to cross a short gap where something occludes the rope) those whose
centroids lie within ``gap_px``. A walk starts at the superpixel of one end point and moves, one
superpixel at a time, to the candidate with the best product of three likelihoods, as in Ariadne:

- **visual**: ``exp(-|c - m|^2 / (2 sigma^2))``, ``c`` the candidate's mean CIELAB colour and ``m``
  the mean colour of the superpixels walked so far. A banded rope (``bands`` > 1) shows several
  colours in turn: the walk keeps the mean of each colour it has walked (a superpixel farther than
  2 sigma from all of them starts a new one, up to ``bands``), ``m`` is the nearest, and while a
  colour is left to discover a candidate's visual likelihood is at least ``new_band_likelihood``
  (the price of entering a band not seen yet: the turn and distance terms decide there);
- **curvature**: a von Mises density on the turn between the last step and this one,
  ``exp(kappa (cos(turn) - 1))`` (1 going straight), zero beyond ``max_turn``;
- **distance**: ``exp(-max(0, d - s) / s)``, ``d`` the step length and ``s`` the superpixel size, so
  skipping a superpixel or jumping a gap costs likelihood.

A walk is *closed* when it reaches a superpixel within ``end_radius_px`` of the other end point; it
is abandoned when no candidate scores above ``min_likelihood`` or it grows past ``max_nodes``. The
first walk from each end takes the best candidate at every step; the others sample candidates in
proportion to their likelihood from the given generator (Ariadne's "arbitrary number of walks");
half start from each end. When the two greedy walks both close over nearly the same superpixels
(intersection over union at least ``greedy_agreement``) the sampled ones are skipped: the path is
settled, and they could only find it again or a less likely one. The closed walk with the highest
mean log-likelihood per step wins. Its superpixel centroids, from end point to end point, are
smoothed by a B-spline (scipy ``splprep``) into the key-point path.

With more than two end-point candidates (a detector of every cable's ends), :func:`partner_ends`
first pairs them: a greedy walk from each candidate runs until it reaches any other candidate, and
each pair so found (from either side) is one cable to walk between.

Pixel coordinates are ``(u, v)`` floats, the pixel in column ``c`` and row ``r`` centred at
``(c + 0.5, r + 0.5)`` (as in :mod:`manipipe.core.camera`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.interpolate import splev, splprep
from scipy.spatial import cKDTree
from skimage.measure import label as label_regions
from skimage.segmentation import slic

from .kernels import merge_targets, slic_rounds, walk_steps

__all__ = ["Superpixels", "Walk", "WalkParams", "WalkResult", "match_cables", "partner_ends", "spline_path",
           "superpixels", "walk_between", "walk_length_px"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Superpixels:
    """An over-segmentation and its graph.

    Attributes:
        labels: ``(H, W)`` label image, ``0`` where no superpixel is (outside the mask), else ``1..n``.
        centroids: ``(n + 1, 2)`` centroid ``(u, v)`` of each label (row 0 unused).
        colors: ``(n + 1, 3)`` mean CIELAB colour of each label (row 0 unused).
        sizes: ``(n + 1,)`` pixel count of each label.
        neighbours: per label, the labels it touches (8-connected), sorted; entry 0 empty.
        size_px: the nominal superpixel side in pixels (``sqrt`` of the mean area).
    """

    labels: NDArray[np.int64]
    centroids: FloatArray
    colors: FloatArray
    sizes: IntArray
    neighbours: tuple[IntArray, ...]
    size_px: float
    steps_cache: dict[float, _Steps] = field(default_factory=dict, init=False, repr=False, compare=False)
    """The walks' step tables per ``gap_px``, made on first use and kept with the graph."""

    @property
    def count(self) -> int:
        """The number of superpixels."""
        return len(self.sizes) - 1

    def label_at(self, point: FloatArray, *, search_px: float) -> int:
        """The superpixel under pixel ``(u, v)``, else the one with the nearest centroid within ``search_px``, or 0."""
        height, width = self.labels.shape
        col, row = math.floor(point[0]), math.floor(point[1])
        if 0 <= row < height and 0 <= col < width and self.labels[row, col] > 0:
            return int(self.labels[row, col])
        if self.count == 0:
            return 0
        distances = np.linalg.norm(self.centroids[1:] - point, axis=1)
        nearest = int(np.argmin(distances))
        return nearest + 1 if distances[nearest] <= search_px else 0


def superpixels(rgb: NDArray[np.uint8], *, size_px: float, compactness: float, sigma: float,
                mask: NDArray[np.bool_] | None = None, method: str = "slic", iterations: int = 5) -> Superpixels:
    """SLIC superpixels of about ``size_px`` x ``size_px`` pixels (inside ``mask`` if given) and their RAG.

    Args:
        rgb: ``(H, W, 3)`` uint8 image.
        size_px: the wanted superpixel side in pixels (their count is the segmented area over its square).
        compactness: SLIC's colour / space trade-off (higher: more square superpixels).
        sigma: SLIC's Gaussian pre-smoothing (``slic`` only).
        mask: where superpixels may lie; everywhere when None.
        method: ``slic``: scikit-image's SLIC (on the whole image, masked when a mask is given);
            ``mask_slic``: SLIC's local k-means in CIELAB + image position run on the mask's pixels
            only (seeds on a ``size_px`` grid snapped to the mask, ``iterations`` rounds, each pixel
            compared with its 9 nearest centres), then split into 8-connected pieces: the same
            superpixels at a cost proportional to the mask's area, not the image's.
        iterations: k-means rounds of ``mask_slic``.

    Returns:
        The superpixels (none when the mask is empty).
    """
    height, width = rgb.shape[:2]
    area = int(mask.sum()) if mask is not None else height * width
    if area == 0:
        empty = np.zeros((height, width), dtype=np.int64)
        return Superpixels(empty, np.zeros((1, 2)), np.zeros((1, 3)), np.zeros(1, dtype=np.int64),
                           (np.zeros(0, np.int64),), size_px)
    if method == "mask_slic":
        if mask is None:
            raise ValueError("mask_slic needs a mask")
        rows, cols = np.nonzero(mask)
        colour = _lab(rgb[rows, cols])
        pieces = _mask_slic(rows, cols, colour, mask.shape, size_px=size_px, compactness=compactness,
                            iterations=iterations)
        top, bottom, left, right = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
        labels = np.zeros_like(pieces)
        labels[top:bottom, left:right] = _merge_small(pieces[top:bottom, left:right],
                                                      min_px=max(1, round(size_px * size_px / 4)))
    else:
        n_segments = max(1, round(area / (size_px * size_px)))
        labels = np.asarray(slic(rgb, n_segments=n_segments, compactness=compactness, sigma=sigma, start_label=1,
                                 mask=mask, channel_axis=-1, enforce_connectivity=True), dtype=np.int64)
        if mask is not None:
            labels[~mask] = 0
        rows, cols = np.nonzero(labels)
        colour = _lab(rgb[rows, cols])
    values = labels[rows, cols]
    used, dense = np.unique(values, return_inverse=True)
    dense = dense.astype(np.int64) + 1
    labels = np.zeros((height, width), dtype=np.int64)
    labels[rows, cols] = dense
    n = len(used)
    sizes = np.bincount(dense, minlength=n + 1).astype(np.int64)
    safe = np.maximum(sizes, 1)
    centroids = np.column_stack([np.bincount(dense, weights=cols + 0.5, minlength=n + 1) / safe,
                                 np.bincount(dense, weights=rows + 0.5, minlength=n + 1) / safe])
    colors = np.column_stack([np.bincount(dense, weights=colour[:, i], minlength=n + 1) / safe for i in range(3)])
    top, bottom, left, right = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    return Superpixels(labels, centroids, colors, sizes, _adjacency(labels[top:bottom, left:right], n),
                       float(math.sqrt(area / max(n, 1))))


def _lab(rgb: NDArray[np.uint8]) -> FloatArray:
    """CIELAB (L 0..100, a and b about -128..127) of ``(N, 3)`` 8-bit RGB pixels, through OpenCV."""
    lab = cv2.cvtColor(np.ascontiguousarray(rgb.reshape(-1, 1, 3)), cv2.COLOR_RGB2LAB).reshape(-1, 3)
    out = lab.astype(np.float64)
    out[:, 0] *= 100.0 / 255.0  # OpenCV's 8-bit Lab: L in 0..255, a and b offset by 128
    out[:, 1:] -= 128.0
    return out


def _mask_slic(rows: IntArray, cols: IntArray, colour: FloatArray, shape: tuple[int, int], *, size_px: float,
               compactness: float, iterations: int) -> NDArray[np.int64]:
    """SLIC's k-means on the mask's pixels only, split into 8-connected pieces; a label image, 0 outside the mask.

    As in SLIC, one centre starts in each ``size_px`` grid cell the mask reaches (at the mean of
    its mask pixels) and a pixel is only ever compared with the centres that started in its own
    and the 8 surrounding cells: a fixed table of 9 candidates per pixel, so an iteration costs
    9 distances per mask pixel and no search.
    """
    xy = np.column_stack([cols + 0.5, rows + 0.5])
    top, left = int(rows.min()), int(cols.min())
    cell_r = ((rows - top) // size_px).astype(np.int64)
    cell_c = ((cols - left) // size_px).astype(np.int64)
    n_r, n_c = int(cell_r.max()) + 2, int(cell_c.max()) + 2
    cell = cell_r * n_c + cell_c
    used, seeds_of = np.unique(cell, return_inverse=True)  # one centre per grid cell the mask reaches
    counts = np.bincount(seeds_of).astype(np.float64)
    centres_xy = np.column_stack([np.bincount(seeds_of, weights=xy[:, i]) / counts for i in range(2)])
    centres_colour = np.column_stack([np.bincount(seeds_of, weights=colour[:, i]) / counts for i in range(3)])
    table = np.full((n_r + 1) * (n_c + 1), -1, dtype=np.int64)  # grid cell (padded by one) -> its centre
    padded = (used // n_c + 1) * (n_c + 1) + (used % n_c + 1)
    table[padded] = np.arange(len(used))
    here = (cell_r + 1) * (n_c + 1) + (cell_c + 1)
    offsets = np.array([dr * (n_c + 1) + dc for dr in (-1, 0, 1) for dc in (-1, 0, 1)])
    candidates = table[np.clip(here[:, None] + offsets[None, :], 0, len(table) - 1)]  # (N, 9), -1: none
    spatial = (compactness / size_px) ** 2
    features = np.ascontiguousarray(np.column_stack([colour, xy]), dtype=np.float64)
    centres = np.ascontiguousarray(np.column_stack([centres_colour, centres_xy]), dtype=np.float64)
    assignment = slic_rounds(features, np.array([1.0, 1.0, 1.0, spatial, spatial]),
                             np.ascontiguousarray(candidates), centres, seeds_of.astype(np.int64), iterations)
    bottom, right = rows.max() + 1, cols.max() + 1
    crop = np.zeros((bottom - top, right - left), dtype=np.int64)
    crop[rows - top, cols - left] = assignment + 1
    labels = np.zeros(shape, dtype=np.int64)
    pieces = label_regions(crop, connectivity=2, background=0)  # type: ignore[no-untyped-call]  # 8-connected
    labels[top:bottom, left:right] = pieces
    return labels


def _merge_small(labels: NDArray[np.int64], *, min_px: int) -> NDArray[np.int64]:
    """Merge every piece under ``min_px`` pixels into the touching piece it shares most border with (as SLIC does).

    Up to four rounds (a merged piece may still be small); each round's border counts are compiled
    (:func:`manipipe.plugins.perception.ariadne.kernels.merge_targets`).
    """
    for _ in range(4):
        sizes = np.bincount(labels.ravel())
        target = merge_targets(np.ascontiguousarray(labels, dtype=np.int64), sizes.astype(np.int64), int(min_px))
        if np.array_equal(target, np.arange(len(sizes))):
            break
        labels = target[labels]
    return labels


def _adjacency(labels: NDArray[np.int64], n: int) -> tuple[IntArray, ...]:
    """Per label, the labels that touch it (8-connected)."""
    pairs = []
    for a, b in ((labels[:, :-1], labels[:, 1:]), (labels[:-1, :], labels[1:, :]),
                 (labels[:-1, :-1], labels[1:, 1:]), (labels[:-1, 1:], labels[1:, :-1])):
        touching = (a != b) & (a > 0) & (b > 0)
        pairs.append(np.column_stack([a[touching], b[touching]]))
    edges = np.concatenate(pairs)
    if len(edges):  # each pair once, the smaller label first (one 1-D unique of the pairs' codes)
        base = np.int64(n + 1)
        codes = np.unique(np.minimum(edges[:, 0], edges[:, 1]) * base + np.maximum(edges[:, 0], edges[:, 1]))
        edges = np.column_stack([codes // base, codes % base])
    both = np.concatenate([edges, edges[:, ::-1]])
    order = np.lexsort((both[:, 1], both[:, 0]))
    both = both[order]
    starts = np.searchsorted(both[:, 0], np.arange(n + 2))
    return tuple(both[starts[i]:starts[i + 1], 1].astype(np.int64) for i in range(n + 1))


@dataclass(frozen=True)
class WalkParams:
    """The walk's likelihood terms and limits (see the module docstring)."""

    walks: int = 8
    greedy_agreement: float = 0.8
    color_sigma: float = 12.0
    kappa: float = 1.0
    max_turn_deg: float = 90.0
    gap_px: float = 0.0
    end_radius_px: float = 0.0
    max_nodes: int = 500
    min_likelihood: float = 0.05
    bands: int = 1
    new_band_likelihood: float = 0.2


@dataclass(frozen=True)
class Walk:
    """One walk: its superpixels in order, whether it reached the other end, its mean log-likelihood per step."""

    nodes: tuple[int, ...]
    closed: bool
    score: float


@dataclass(frozen=True)
class WalkResult:
    """The best closed walk from end point ``a`` to ``b`` (``None`` if no walk closed), and every walk tried."""

    best: Walk | None
    walks: tuple[Walk, ...]
    reason: str = ""


def walk_between(graph: Superpixels, a: FloatArray, b: FloatArray, params: WalkParams, *,
                 rng: np.random.Generator) -> WalkResult:
    """Walk the superpixel graph from end point ``a`` to end point ``b`` (and back), keep the most likely closed walk.

    The returned best walk runs from ``a``'s superpixel to ``b``'s, whichever end it was started from.
    """
    size = graph.size_px
    end_radius = max(params.end_radius_px, size)
    start = {0: graph.label_at(a, search_px=2.0 * size), 1: graph.label_at(b, search_px=2.0 * size)}
    if start[0] == 0 or start[1] == 0:
        which = "first" if start[0] == 0 else "second"
        return WalkResult(None, (), f"the {which} end point lies on no superpixel (nor within {2.0 * size:.0f} px "
                          "of one)")
    if start[0] == start[1]:
        return WalkResult(Walk((start[0],), True, 0.0), (Walk((start[0],), True, 0.0),))
    centroids = graph.centroids
    ends = (np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    near_end = {k: set(np.flatnonzero(np.linalg.norm(centroids - ends[k], axis=1) <= end_radius).tolist()) - {0}
                | {start[k]} for k in (0, 1)}
    reach = _candidates(graph, params.gap_px)
    walks: list[Walk] = []
    for index in range(max(1, params.walks)):
        if index == 2 and _agreement(walks[0], walks[1]) >= params.greedy_agreement:
            break  # both greedy walks joined the ends over (nearly) the same superpixels: nothing left to sample
        origin = index % 2  # half the walks from each end
        greedy = index < 2
        walk = _one_walk(graph, start[origin], near_end[1 - origin], ends[origin], params, reach,
                         rng=None if greedy else rng)
        if origin == 1:
            walk = Walk(walk.nodes[::-1], walk.closed, walk.score)
        walks.append(walk)
    closed = [w for w in walks if w.closed]
    if not closed:
        longest = max(len(w.nodes) for w in walks)
        return WalkResult(None, tuple(walks), f"no walk joined the end points ({len(walks)} walks, the longest "
                          f"{longest} superpixels)")
    best = max(closed, key=lambda w: (w.score, -len(w.nodes)))
    return WalkResult(best, tuple(walks))


def partner_ends(graph: Superpixels, ends: list[FloatArray], params: WalkParams) -> list[tuple[int, int]]:
    """The pairs ``(i, j)``, ``i < j``, of ``ends`` that one cable joins, as far as greedy walks tell.

    From each end point a greedy walk runs until it comes within ``end_radius_px`` (at least a
    superpixel) of any other end point; the nearest of those it reached is its partner. Every pair
    so found, from either side, is kept: a greedy walk may turn onto another cable at a crossing,
    and the pair it found is walked in full (:func:`walk_between`) with the others, for the caller
    to choose from. (Keeping only the pairs whose ends reach each other drops the rope where one of
    its own walks turned away: 42 of 95 hard held-out frames walked the rope instead of 46.) An end
    on no superpixel is skipped. The pairs come in the order of their first end.
    """
    size = graph.size_px
    end_radius = max(params.end_radius_px, size)
    points = [np.asarray(e, dtype=np.float64) for e in ends]
    start = [graph.label_at(p, search_px=2.0 * size) for p in points]
    centroids = graph.centroids
    near = [set(np.flatnonzero(np.linalg.norm(centroids - p, axis=1) <= end_radius).tolist()) - {0} | {s}
            for p, s in zip(points, start, strict=True)]
    reach = _candidates(graph, params.gap_px)
    partner: dict[int, int] = {}
    for i, first in enumerate(start):
        others = [j for j in range(len(points)) if j != i and start[j] != 0 and start[j] != first]
        if first == 0 or not others:
            continue
        goal = set().union(*(near[j] for j in others))
        walk = _one_walk(graph, first, goal - near[i] or goal, points[i], params, reach, rng=None)
        if walk.closed:
            last = centroids[walk.nodes[-1]]
            partner[i] = min((j for j in others if walk.nodes[-1] in near[j]),
                             key=lambda j: float(np.linalg.norm(points[j] - last)))
    pairs: list[tuple[int, int]] = []
    for i, j in sorted(partner.items()):
        if (min(i, j), max(i, j)) not in pairs:
            pairs.append((min(i, j), max(i, j)))
    return pairs


def match_cables(edges: list[tuple[int, int, float]]) -> list[int]:
    """A matching of the end points by their walks: each end in one pair at most, as many pairs as can be.

    Of the matchings with the most pairs, the one of the largest summed weight: one cable per pair
    of ends, so two walks that each changed cables at a crossing lose to the two walks along the
    cables, which leave no end over.

    Args:
        edges: ``(i, j, weight)`` per closed walk between end points ``i`` and ``j`` (at most 16 ends).

    Returns:
        The indices of the chosen edges.
    """
    ends = sorted({e for i, j, _ in edges for e in (i, j)})
    if len(ends) > 16:
        raise ValueError(f"match_cables takes at most 16 end points, got {len(ends)}")
    bit = {e: 1 << k for k, e in enumerate(ends)}
    by_end: dict[int, list[int]] = {e: [] for e in ends}
    for index, (i, j, _) in enumerate(edges):
        by_end[i].append(index)
        by_end[j].append(index)

    @functools.cache
    def best(used: int) -> tuple[int, float, tuple[int, ...]]:
        free = next((e for e in ends if not used & bit[e]), None)
        if free is None:
            return 0, 0.0, ()
        choice = best(used | bit[free])  # this end left unpaired
        for index in by_end[free]:
            i, j, weight = edges[index]
            other = j if i == free else i
            if used & bit[other] or other == free:
                continue
            count, total, chosen = best(used | bit[free] | bit[other])
            if (count + 1, total + weight) > choice[:2]:
                choice = (count + 1, total + weight, (index, *chosen))
        return choice

    return list(best(0)[2])


def walk_length_px(graph: Superpixels, walk: Walk, a: FloatArray, b: FloatArray) -> float:
    """The length (px) of the polyline from ``a`` through the walk's centroids to ``b``."""
    points = np.vstack([np.asarray(a, dtype=np.float64), graph.centroids[list(walk.nodes)],
                        np.asarray(b, dtype=np.float64)])
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def _agreement(first: Walk, second: Walk) -> float:
    """The intersection over union of two walks' superpixels if both closed, else 0."""
    if not (first.closed and second.closed):
        return 0.0
    a, b = set(first.nodes), set(second.nodes)
    return len(a & b) / len(a | b)


@dataclass(frozen=True)
class _Steps:
    """What never changes during the walks: per superpixel, the candidates and the steps to them (CSR rows).

    The candidates of superpixel ``i`` are the entries ``indptr[i]:indptr[i + 1]``.
    """

    indptr: IntArray
    options: IntArray
    units: FloatArray
    """``(m, 2)``: the unit vector of each step."""
    distance: FloatArray
    """The distance likelihood of each step, ``exp(-max(0, d - s) / s)``."""
    colours: FloatArray
    """``(m, 3)``: each candidate's mean CIELAB colour."""
    node_colours: FloatArray
    """``(n + 1, 3)``: the graph's colours (then its pixel counts and centroids), as the kernel takes them."""
    node_sizes: FloatArray
    centroids: FloatArray


def _candidates(graph: Superpixels, gap_px: float) -> _Steps:
    """Per superpixel, every one a step may reach (touching, two touches away past a sliver, within ``gap_px``).

    One sparse product gives the two-touch reach of every superpixel at once; each row is sorted.
    A graph's steps are computed once per ``gap_px`` and kept with it: the pairing walks and the
    walks between the pairs share them.
    """
    if gap_px in graph.steps_cache:
        return graph.steps_cache[gap_px]
    n = graph.count
    rows = np.repeat(np.arange(n + 1), [len(nb) for nb in graph.neighbours])
    cols = np.concatenate(graph.neighbours) if n else np.zeros(0, dtype=np.int64)
    touch = sparse.csr_matrix((np.ones(len(cols)), (rows, cols)), shape=(n + 1, n + 1))
    reach = touch + touch @ touch
    if gap_px > 0 and n:
        pairs = cKDTree(graph.centroids[1:]).query_pairs(gap_px, output_type="ndarray") + 1
        near = sparse.csr_matrix((np.ones(2 * len(pairs)), (np.concatenate([pairs[:, 0], pairs[:, 1]]),
                                                             np.concatenate([pairs[:, 1], pairs[:, 0]]))),
                                 shape=(n + 1, n + 1))
        reach = reach + near
    reach = sparse.csr_matrix(reach)
    reach.setdiag(0)
    reach.eliminate_zeros()
    reach.sort_indices()
    size = graph.size_px
    reached = reach.indices.astype(np.int64)
    sources = np.repeat(np.arange(n + 1), np.diff(reach.indptr))
    step = graph.centroids[reached] - graph.centroids[sources]
    length = np.maximum(np.hypot(step[:, 0], step[:, 1]), 1e-9)
    steps = _Steps(reach.indptr.astype(np.int64), reached, np.ascontiguousarray(step / length[:, None]),
                   np.exp(-np.maximum(0.0, length - size) / size), np.ascontiguousarray(graph.colors[reached]),
                   np.ascontiguousarray(graph.colors, dtype=np.float64), graph.sizes.astype(np.float64),
                   np.ascontiguousarray(graph.centroids, dtype=np.float64))
    graph.steps_cache[gap_px] = steps
    return steps


def _one_walk(graph: Superpixels, first: int, goal: set[int], origin: FloatArray, params: WalkParams,
              reach: _Steps, *, rng: np.random.Generator | None) -> Walk:
    """One walk from superpixel ``first`` until it reaches ``goal``; greedy when ``rng`` is None, else sampled.

    Each step takes (greedy) or draws in proportion (sampled) among the superpixels not walked yet
    the one with the best product of the visual likelihood (to the nearest colour band walked so
    far), the distance likelihood and the von Mises turn likelihood (nothing past ``max_turn_deg``);
    the walk stops where no candidate is left at ``min_likelihood`` or more. The loop is compiled
    (:func:`manipipe.plugins.perception.ariadne.kernels.walk_steps`).
    """
    targets = np.zeros(graph.count + 1, dtype=bool)
    targets[list(goal)] = True
    uniforms = rng.random(params.max_nodes) if rng is not None else np.zeros(0)
    nodes, closed, score = walk_steps(
        int(first), targets, np.asarray(origin, dtype=np.float64), reach.indptr, reach.options, reach.units,
        reach.distance, reach.colours, reach.node_colours, reach.node_sizes, reach.centroids,
        float(graph.size_px), math.cos(math.radians(params.max_turn_deg)), 2.0 * params.color_sigma ** 2,
        float(params.kappa), float(params.min_likelihood), int(params.max_nodes), max(1, int(params.bands)),
        float(params.new_band_likelihood), (2.0 * params.color_sigma) ** 2, uniforms)
    return Walk(tuple(int(node) for node in nodes), bool(closed), float(score))


def spline_path(points: FloatArray, *, smoothing_px: float, samples: int = 400) -> FloatArray:
    """A smoothing B-spline through ordered ``points`` (scipy ``splprep``), evaluated at ``samples`` points.

    ``smoothing_px`` is the allowed root-mean-square distance of the points from the curve; the end
    points are kept. Fewer than 4 distinct points are returned as they are (a lower-degree spline
    would add nothing).

    A nearly interpolating fit can pass its points and still swing far out between unevenly spaced
    ones (tens of thousands of pixels, found on a walk of 28 centroids): a curve that leaves the
    points' bounding box, grown by their longest step, is fitted again with ten times the smoothing
    (up to three times), and otherwise the points themselves are the path.
    """
    points = np.asarray(points, dtype=np.float64)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-6])
    points = points[keep]
    if len(points) < 4:
        return points
    reach = float(np.max(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    low, high = points.min(axis=0) - reach, points.max(axis=0) + reach
    smoothing = len(points) * smoothing_px ** 2
    for _ in range(4):
        tck, _ = splprep(points.T, s=smoothing, k=3)
        curve = np.column_stack(splev(np.linspace(0.0, 1.0, samples), tck))
        if np.all(np.isfinite(curve)) and np.all(curve >= low) and np.all(curve <= high):
            curve[0], curve[-1] = points[0], points[-1]
            return np.asarray(curve, dtype=np.float64)
        smoothing = max(10.0 * smoothing, float(len(points)))
    return points
