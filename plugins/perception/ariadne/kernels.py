"""The loops of Ariadne compiled by Numba: one walk on the superpixel graph, and SLIC's k-means on a mask.

Each step of an Ariadne walk looks at a dozen candidate superpixels; done with NumPy, the cost of
a step is the overhead of some twenty array calls on arrays of a dozen entries, and a frame's walks
(two greedy, up to six sampled, and one pairing walk per detected end point) took about half of
the whole perception's time. Compiled, a step costs microseconds. The likelihoods are those of
:mod:`manipipe.plugins.perception.ariadne.walk` (its module docstring), computed in the same order.

SLIC's local k-means (``mask_slic``) compares every mask pixel with the centres of its own and the
8 surrounding grid cells for a few rounds: in NumPy, each round makes several ``(N, 9)`` arrays;
compiled, it is one pass over the pixels per round with the same arithmetic in the same order.

The compiled code is cached on disk (``cache=True``): the first walk in a fresh environment
compiles it once (a few seconds), later processes load it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.typed import Dict
from numpy.typing import NDArray

__all__ = ["merge_targets", "slic_rounds", "walk_steps"]


@njit(cache=True, nogil=True)
def _nearest_band(colour: NDArray[np.float64], means: NDArray[np.float64], used: int) -> tuple[float, int]:
    """The squared distance from ``colour`` to the nearest of the first ``used`` band means, and that band."""
    least, nearest = math.inf, 0
    for b in range(used):
        squared = 0.0
        for c in range(3):
            d = colour[c] - means[b, c]
            squared += d * d
        if squared < least:
            least, nearest = squared, b
    return least, nearest


@njit(cache=True, nogil=True)
def walk_steps(first: int, goal: NDArray[np.bool_], origin: NDArray[np.float64],
               indptr: NDArray[np.int64], options: NDArray[np.int64], units: NDArray[np.float64],
               distance: NDArray[np.float64], colours: NDArray[np.float64], node_colours: NDArray[np.float64],
               node_sizes: NDArray[np.float64], centroids: NDArray[np.float64], size_px: float,
               cos_limit: float, two_sigma2: float, kappa: float, floor: float, max_nodes: int, bands: int,
               new_band_likelihood: float, join: float, uniforms: NDArray[np.float64],
               ) -> tuple[NDArray[np.int64], bool, float]:
    """One walk from superpixel ``first`` until it reaches a superpixel where ``goal`` is true.

    Args:
        first: the superpixel the walk starts on.
        goal: ``(n + 1,)`` where the walk may end.
        origin: the end point ``(u, v)`` the walk starts from (the first step's direction is away from it).
        indptr: the candidates of superpixel ``i`` are the entries ``indptr[i]:indptr[i + 1]`` (CSR rows).
        options: per candidate entry, the candidate superpixel.
        units: ``(m, 2)`` per entry, the step's unit vector.
        distance: per entry, the step's distance likelihood.
        colours: ``(m, 3)`` per entry, the candidate's mean CIELAB colour.
        node_colours: ``(n + 1, 3)`` per superpixel, its mean CIELAB colour.
        node_sizes: per superpixel, its pixel count.
        centroids: ``(n + 1, 2)`` per superpixel, its centroid ``(u, v)``.
        size_px: the nominal superpixel side.
        cos_limit: the cosine of the largest turn a step may make.
        two_sigma2: twice the colour variance of the visual likelihood.
        kappa: the von Mises concentration of the turn likelihood.
        floor: the least likelihood a step may have.
        max_nodes: a walk this long is abandoned.
        bands: the colour bands a walk may discover.
        new_band_likelihood: the least visual likelihood of a colour while a band is still free.
        join: the squared colour distance within which a colour joins a band.
        uniforms: one uniform draw in [0, 1) per step for a sampled walk; empty for the greedy walk.

    Returns:
        The walk's superpixels, whether it reached the goal, and its mean log-likelihood per step.
    """
    sampled = len(uniforms) > 0
    nodes = np.empty(max_nodes, dtype=np.int64)
    visited = np.zeros(len(node_sizes), dtype=np.bool_)
    nodes[0] = first
    count = 1
    visited[first] = True
    means = np.zeros((max(1, bands), 3))
    weights = np.zeros(max(1, bands))
    for c in range(3):
        means[0, c] = node_colours[first, c]
    weights[0] = node_sizes[first]
    used = 1
    dx, dy = centroids[first, 0] - origin[0], centroids[first, 1] - origin[1]
    norm = math.sqrt(dx * dx + dy * dy)
    aimed = norm > 0.5 * size_px  # a first direction only from an end point off the first superpixel
    dir_x, dir_y = (dx / norm, dy / norm) if aimed else (0.0, 0.0)
    log_sum = 0.0
    widest = 0
    for i in range(len(indptr) - 1):
        widest = max(widest, indptr[i + 1] - indptr[i])
    likelihood = np.zeros(max(1, widest))
    closed = False
    while count < max_nodes:
        current = nodes[count - 1]
        if goal[current] and count > 1:
            closed = True
            break
        start, stop = indptr[current], indptr[current + 1]
        best, best_likelihood, total = -1, -1.0, 0.0
        for e in range(start, stop):
            value = 0.0
            if not visited[options[e]]:
                nearest, _ = _nearest_band(colours[e], means, used)
                value = math.exp(-max(nearest, 0.0) / two_sigma2)
                if used < bands:
                    value = max(value, new_band_likelihood)
                value *= distance[e]
                if aimed:
                    cosine = units[e, 0] * dir_x + units[e, 1] * dir_y
                    value = value * math.exp(kappa * (cosine - 1.0)) if cosine >= cos_limit else 0.0
                if value > best_likelihood:
                    best, best_likelihood = e, value
                if value >= floor:
                    total += value
            likelihood[e - start] = value
        if best < 0:  # every candidate walked already
            break
        if not sampled:
            if best_likelihood < floor:
                break
            chosen = best
        else:
            if total <= 0.0:
                break
            draw = uniforms[count - 1] * total
            running, chosen = 0.0, -1
            for e in range(start, stop):
                value = likelihood[e - start]
                if value >= floor and value > 0.0:
                    running += value
                    chosen = e
                    if running > draw:
                        break
        node = options[chosen]
        log_sum += math.log(likelihood[chosen - start])
        dir_x, dir_y = units[chosen, 0], units[chosen, 1]
        aimed = True
        nodes[count] = node
        count += 1
        visited[node] = True
        weight = node_sizes[node]
        nearest_band = 0
        if bands > 1:  # the nearest band, or a new one for a colour further than ``join`` from every band
            least, nearest_band = _nearest_band(node_colours[node], means, used)
            if least > join and used < bands:
                for c in range(3):
                    means[used, c] = node_colours[node, c]
                weights[used] = weight
                used += 1
                continue
        merged = weights[nearest_band] + weight
        for c in range(3):
            means[nearest_band, c] = (means[nearest_band, c] * weights[nearest_band] + node_colours[node, c] * weight
                                      ) / merged
        weights[nearest_band] = merged
    if not closed:
        closed = bool(goal[nodes[count - 1]]) and count > 1
    return nodes[:count].copy(), closed, log_sum / max(1, count - 1)


@njit(cache=True, nogil=True)
def slic_rounds(features: NDArray[np.float64], scales: NDArray[np.float64], candidates: NDArray[np.int64],
                centres: NDArray[np.float64], assignment: NDArray[np.int64], rounds: int) -> NDArray[np.int64]:
    """SLIC's k-means rounds: each pixel to the nearest of its candidate centres, then each centre to its pixels' mean.

    Args:
        features: ``(N, f)`` per pixel, its features (CIELAB colour, then position).
        scales: ``(f,)`` the weight of each feature's squared difference.
        candidates: ``(N, 9)`` per pixel, the centres it may join (``-1``: none).
        centres: ``(K, f)`` the centres' features at the start; updated in place.
        assignment: ``(N,)`` the centre of each pixel before the first round.
        rounds: how many rounds.

    Returns:
        Each pixel's centre after the last round (a centre no pixel joined keeps its features).
    """
    n, f = features.shape
    k = centres.shape[0]
    out = assignment.copy()
    sums = np.zeros((k, f))
    counts = np.zeros(k)
    for _ in range(max(1, rounds)):
        for i in range(n):
            best, best_distance = -1, math.inf
            first = -1
            for slot in range(candidates.shape[1]):
                centre = candidates[i, slot]
                if centre < 0:
                    continue
                if first < 0:
                    first = centre
                distance = 0.0
                for j in range(f):
                    d = features[i, j] - centres[centre, j]
                    distance += d * d if scales[j] == 1.0 else scales[j] * (d * d)
                if distance < best_distance:
                    best, best_distance = centre, distance
            out[i] = best if best >= 0 else max(first, 0)
        sums[:] = 0.0
        counts[:] = 0.0
        for i in range(n):
            counts[out[i]] += 1.0
            for j in range(f):
                sums[out[i], j] += features[i, j]
        for c in range(k):
            if counts[c] > 0:
                for j in range(f):
                    centres[c, j] = sums[c, j] / counts[c]
    return out


@njit(cache=True, nogil=True)
def merge_targets(labels: NDArray[np.int64], sizes: NDArray[np.int64], min_px: int) -> NDArray[np.int64]:
    """One round of SLIC's small-piece merge: per label, the label it becomes (itself unless merged).

    A piece of fewer than ``min_px`` pixels (label > 0) becomes the touching piece (4-connected,
    label > 0) it shares the most border pixels with; ties go to the larger neighbour, then to the
    higher label.

    Args:
        labels: ``(H, W)`` label image, 0 the background.
        sizes: per label, its pixel count.
        min_px: pieces under this size are merged.

    Returns:
        ``(len(sizes),)`` each label's target.
    """
    n = len(sizes)
    target = np.arange(n)
    small = np.zeros(n, dtype=np.bool_)
    any_small = False
    for label in range(1, n):
        if 0 < sizes[label] < min_px:
            small[label] = True
            any_small = True
    if not any_small:
        return target
    counts = Dict.empty(key_type=types.int64, value_type=types.int64)  # small label * n + neighbour -> border
    height, width = labels.shape
    for r in range(height):
        for c in range(width):
            a = labels[r, c]
            if a <= 0:
                continue
            for dr, dc in ((0, 1), (1, 0)):
                rr, cc = r + dr, c + dc
                if rr >= height or cc >= width:
                    continue
                b = labels[rr, cc]
                if b <= 0 or b == a:
                    continue
                if small[a]:
                    key = a * n + b
                    counts[key] = counts.get(key, 0) + 1
                if small[b]:
                    key = b * n + a
                    counts[key] = counts.get(key, 0) + 1
    best_count = np.zeros(n, dtype=np.int64)
    best_size = np.full(n, -1, dtype=np.int64)
    for key, count in counts.items():
        a, b = key // n, key % n
        if (count, sizes[b], b) > (best_count[a], best_size[a], target[a] if best_size[a] >= 0 else -1):
            best_count[a], best_size[a], target[a] = count, sizes[b], b
    return target
