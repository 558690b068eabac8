"""The longest ordered walk through a rope mask's skeleton, from one end point to the other.

The skeleton's pixels form an 8-connected graph (edge weights 1 and sqrt(2)). Each connected part
of it is reduced to nodes (free ends and clusters of junction pixels) and the branches between
them, and :func:`longest_skeleton_path` searches that graph for the trail from a free end that
covers most of the skeleton: the tree diameter when the skeleton has no loop, so short spurs are
ignored, and a walk round the loop when the rope crosses itself. A closed ring is opened at its
first pixel in raster order; a part with too many branches falls back to a double Dijkstra sweep.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["SkeletonWalk", "longest_skeleton_path"]

_SQRT2 = math.sqrt(2.0)
_OFFSETS: tuple[tuple[int, int, float], ...] = (
    (-1, -1, _SQRT2), (-1, 0, 1.0), (-1, 1, _SQRT2), (0, -1, 1.0),
    (0, 1, 1.0), (1, -1, _SQRT2), (1, 0, 1.0), (1, 1, _SQRT2),
)


@dataclass(frozen=True)
class SkeletonWalk:
    """An ordered walk through skeleton pixels.

    Attributes:
        pixels: ``(K, 2)`` ``(row, col)`` pixel indices in walk order.
        length: geodesic length of the walk in pixels (steps weigh 1 or sqrt(2)).
        free_ends: whether the first / last pixel is a free end of the skeleton (one neighbour);
            False where the walk stops at a junction or opens a closed ring.
    """

    pixels: NDArray[np.intp]
    length: float
    free_ends: tuple[bool, bool]

    def reversed(self) -> SkeletonWalk:
        """The same walk in the other direction."""
        return SkeletonWalk(self.pixels[::-1], self.length, (self.free_ends[1], self.free_ends[0]))


@dataclass(frozen=True)
class _Branch:
    start: int  # node (cluster) ids
    stop: int
    pixels: list[int]  # pixel ids, start node pixel to stop node pixel
    length: float


class _SearchBudgetError(Exception):
    """Internal signal: the longest-trail search is too big; use the double sweep instead."""


_MAX_BRANCHES = 48
_MAX_SEARCH_STEPS = 20_000


def longest_skeleton_path(skeleton: NDArray[np.bool_], *, max_reuse_px: float = 0.0) -> SkeletonWalk:
    """The walk along a skeleton's 8-connected pixel graph that covers most of it, from a free end.

    Each connected part of the skeleton is reduced to nodes (free ends and clusters of junction
    pixels) and branches between them. The walk starts at a free end, never turns back on the
    branch it just took, and uses each branch once, except that a branch between two junctions no
    longer than ``max_reuse_px`` may be used twice (where a rope crosses itself at a shallow angle
    the two strands merge into such a bar). It maximises the length of skeleton covered, then
    prefers ending at a free end, then a shorter walk. On a tree this is the diameter, so short
    spurs are ignored; through a self-crossing the walk goes round the loop, as the rope does; a
    closed ring is opened at its first pixel in raster order. A part with too many branches falls
    back to a double Dijkstra sweep (the geodesic diameter). The longest part's walk wins; ties are
    broken by raster order, so the result is deterministic.

    Args:
        skeleton: ``(H, W)`` boolean skeleton.
        max_reuse_px: longest junction-to-junction branch the walk may take twice.

    Returns:
        The walk (no pixels for an empty skeleton).
    """
    coords = np.argwhere(skeleton)
    n = len(coords)
    if n == 0:
        return SkeletonWalk(np.zeros((0, 2), dtype=np.intp), 0.0, (False, False))
    height, width = skeleton.shape
    index = np.full((height + 2, width + 2), -1, dtype=np.int64)
    rows, cols = coords[:, 0] + 1, coords[:, 1] + 1
    index[rows, cols] = np.arange(n)
    neighbours: list[list[tuple[int, float]]] = [[] for _ in range(n)]
    for dr, dc, weight in _OFFSETS:
        other = index[rows + dr, cols + dc]
        for i in np.flatnonzero(other >= 0).tolist():
            neighbours[i].append((int(other[i]), weight))
    seen = np.zeros(n, dtype=bool)
    best: tuple[list[int], float, tuple[bool, bool]] = ([], -1.0, (False, False))
    for start in range(n):
        if seen[start]:
            continue
        part = _flood(neighbours, start)
        seen[part] = True
        walk = _walk_part(neighbours, part, max_reuse_px)
        if walk[1] > best[1]:
            best = walk
    pixels, length, free_ends = best
    return SkeletonWalk(coords[np.asarray(pixels, dtype=np.intp)], length, free_ends)


def _flood(neighbours: list[list[tuple[int, float]]], start: int) -> list[int]:
    part, stack, seen = [], [start], {start}
    while stack:
        node = stack.pop()
        part.append(node)
        for other, _ in neighbours[node]:
            if other not in seen:
                seen.add(other)
                stack.append(other)
    return sorted(part)


def _walk_part(
    neighbours: list[list[tuple[int, float]]], part: list[int], max_reuse_px: float
) -> tuple[list[int], float, tuple[bool, bool]]:
    """The longest walk of one connected part of the skeleton: pixel ids, length, free ends."""
    degree = {i: len(neighbours[i]) for i in part}
    if len(part) > 2 and all(d == 2 for d in degree.values()):
        return _open_ring(neighbours, part)
    try:
        return _longest_trail(neighbours, part, degree, max_reuse_px)
    except _SearchBudgetError:
        return _double_sweep(neighbours, part[0], degree)


def _open_ring(
    neighbours: list[list[tuple[int, float]]], part: list[int]
) -> tuple[list[int], float, tuple[bool, bool]]:
    start = part[0]
    walk, length = [start], 0.0
    previous, current = -1, start
    while True:
        options = [(other, w) for other, w in neighbours[current] if other != previous]
        following, weight = options[0]
        if following == start:
            return walk, length, (False, False)
        walk.append(following)
        length += weight
        previous, current = current, following


def _longest_trail(
    neighbours: list[list[tuple[int, float]]], part: list[int], degree: dict[int, int], max_reuse_px: float
) -> tuple[list[int], float, tuple[bool, bool]]:
    # nodes: every free end (degree <= 1) alone, and each 8-connected cluster of junction pixels
    node_of: dict[int, int] = {}
    node_pixel: list[int] = []
    for pixel in part:
        if degree[pixel] == 2 or pixel in node_of:
            continue
        node = len(node_pixel)
        node_pixel.append(pixel)
        node_of[pixel] = node
        stack = [pixel] if degree[pixel] >= 3 else []
        while stack:
            current = stack.pop()
            for other, _ in neighbours[current]:
                if degree[other] >= 3 and other not in node_of:
                    node_of[other] = node
                    stack.append(other)
    free = [degree[p] <= 1 for p in node_pixel]
    branches: list[_Branch] = []
    traced: set[int] = set()
    for pixel in part:
        if pixel not in node_of:
            continue
        for other, weight in neighbours[pixel]:
            if other in node_of:
                if node_of[other] != node_of[pixel] and pixel < other:
                    branches.append(_Branch(node_of[pixel], node_of[other], [pixel, other], weight))
                continue
            if other in traced:
                continue
            pixels, length = [pixel, other], weight
            previous, current = pixel, other
            while current not in node_of:
                traced.add(current)
                following, step = next((o, w) for o, w in neighbours[current] if o != previous)
                pixels.append(following)
                length += step
                previous, current = current, following
            if node_of[current] != node_of[pixel] or length >= 4.0:  # drop tiny loops inside a junction
                branches.append(_Branch(node_of[pixel], node_of[current], pixels, length))
            if len(branches) > _MAX_BRANCHES:
                raise _SearchBudgetError
    incident: list[list[tuple[int, int, bool]]] = [[] for _ in node_pixel]
    for b, branch in enumerate(branches):
        incident[branch.start].append((b, branch.stop, True))
        if branch.stop != branch.start:
            incident[branch.stop].append((b, branch.start, False))
        else:
            incident[branch.start].append((b, branch.start, False))
    allowed = [
        2 if (b.start != b.stop and not free[b.start] and not free[b.stop] and b.length <= max_reuse_px) else 1
        for b in branches
    ]
    starts = [node for node, is_free in enumerate(free) if is_free] or [0]
    uses = [0] * len(branches)
    trail: list[tuple[int, bool]] = []
    best_key: tuple[float, bool, float] = (-1.0, False, 0.0)
    best: tuple[int, list[tuple[int, bool]], int] = (0, [], 0)
    steps = 0

    def search(node: int, covered: float, walked: float, origin: int, last: int) -> None:
        nonlocal best_key, best, steps
        steps += 1
        if steps > _MAX_SEARCH_STEPS:
            raise _SearchBudgetError
        key = (covered, free[node] and bool(trail), -walked)
        if key > best_key:
            best_key, best = key, (origin, list(trail), node)
        for b, other, forward in incident[node]:
            if uses[b] < allowed[b] and b != last:
                uses[b] += 1
                trail.append((b, forward))
                gain = branches[b].length if uses[b] == 1 else 0.0
                search(other, covered + gain, walked + branches[b].length, origin, b)
                trail.pop()
                uses[b] -= 1

    for origin in starts:
        search(origin, 0.0, 0.0, origin, -1)
    origin, best_trail, last = best
    walk = [node_pixel[origin]]
    for b, forward in best_trail:
        pixels = branches[b].pixels if forward else branches[b].pixels[::-1]
        if pixels[0] != walk[-1]:  # enter and leave a junction cluster by different pixels
            walk.extend(_inside_cluster(neighbours, node_of, walk[-1], pixels[0])[1:])
        walk.extend(pixels[1:])
    steps_of = {(a, o): w for a in walk for o, w in neighbours[a]}
    length = float(sum(steps_of[pair] for pair in itertools.pairwise(walk)))
    return walk, length, (free[origin], free[last] and bool(best_trail))


def _inside_cluster(
    neighbours: list[list[tuple[int, float]]], node_of: dict[int, int], a: int, b: int
) -> list[int]:
    """The shortest pixel path from ``a`` to ``b`` through their junction cluster."""
    cluster = node_of[a]
    dist = {a: 0.0}
    parent = {a: a}
    heap: list[tuple[float, int]] = [(0.0, a)]
    while heap:
        d, current = heapq.heappop(heap)
        if current == b:
            break
        if d > dist[current]:
            continue
        for other, weight in neighbours[current]:
            if node_of.get(other) == cluster and d + weight < dist.get(other, math.inf):
                dist[other] = d + weight
                parent[other] = current
                heapq.heappush(heap, (d + weight, other))
    path = [b]
    while path[-1] != a:
        path.append(parent[path[-1]])
    return path[::-1]


def _double_sweep(
    neighbours: list[list[tuple[int, float]]], start: int, degree: dict[int, int]
) -> tuple[list[int], float, tuple[bool, bool]]:
    """The farthest pixel from ``start``, then the geodesic path to the pixel farthest from that one."""
    dist, _ = _dijkstra(neighbours, start)
    first = int(np.argmax(np.where(np.isfinite(dist), dist, -1.0)))
    dist, parent = _dijkstra(neighbours, first)
    last = int(np.argmax(np.where(np.isfinite(dist), dist, -1.0)))
    path = [last]
    while parent[path[-1]] >= 0:
        path.append(int(parent[path[-1]]))
    path.reverse()
    return path, float(dist[last]), (degree[first] <= 1, degree[last] <= 1)


def _dijkstra(
    neighbours: list[list[tuple[int, float]]], source: int
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    dist = np.full(len(neighbours), np.inf)
    parent = np.full(len(neighbours), -1, dtype=np.int64)
    dist[source] = 0.0
    heap: list[tuple[float, int]] = [(0.0, source)]
    while heap:
        d, node = heapq.heappop(heap)
        if d > dist[node]:
            continue
        for other, weight in neighbours[node]:
            candidate = d + weight
            if candidate < dist[other]:
                dist[other] = candidate
                parent[other] = node
                heapq.heappush(heap, (candidate, other))
    return dist, parent
