"""Rope perception on held-out self-labelled renders: every component, every appearance, both engines.

Usage (from the repository root, after ``manipipe perception-data`` wrote a held-out set)::

    .venv/bin/manipipe perception-data examples/perception/data.yaml --out data/dlo_held_out -o seed=1 -o frames=240
    .venv/bin/python benchmarks/dlo_perception.py --data data/dlo_held_out --out benchmarks/results/dlo_perception
    .venv/bin/python benchmarks/dlo_perception.py --data DIR --out /tmp/p --components threshold ariadne_true_ends
    .venv/bin/python benchmarks/dlo_perception.py --data DIR --out /tmp/k4 --components ariadne_given_mask \
        --params '{"kappa": 4.0}' --figures 0 --no-ceiling           # a param changed in every component scored

Per frame and component: the mask IoU against the manipulated rope's ground-truth mask, the path
error (the mean, over both directions, of the distance from each key point of one path to the
other path: percept to the rope's projected vertices and back), the end-point error (the mean
distance of the two ends, best pairing) and the wall time of ``perceive`` on one core (torch and
OpenCV limited to one thread). A frame a component does not find scores IoU 0 and counts as a
miss; its path and end-point errors are left out of the means (the miss rate is beside them).
Results: ``OUT/perception.json`` (every frame), ``OUT/perception.md`` (mean and median per engine,
appearance and component).

Also the **resolution ceiling** (``OUT/resolution_ceiling.md`` / ``.json``): the IoU a perfect mask
network would score through the shipped network's input size: each frame's true rope mask made
into the mask head's target as a recipe makes it (``mask_labels``: ``binary``, 1 wherever the
input pixel's sample touches the rope; ``area``, the fraction of the input pixel it covers), mapped
back to the frame as the network's logits are (bilinear) and cut at one half: what is lost is lost
to the input's resolution and the target's kind, whatever the network learns. Also ``binary`` at
twice the input's size.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

COMPONENTS: dict[str, tuple[str, dict[str, Any]]] = {
    "threshold": ("threshold", {}),
    "dlo_segmentation": ("dlo_segmentation", {}),
    "dlo_endpoints": ("dlo_endpoints", {}),
    "ariadne_threshold": ("ariadne", {"mask": "threshold", "endpoints": "mask_skeleton"}),
    "ariadne_learned": ("ariadne", {"mask": "learned", "endpoints": "detector"}),
    "ariadne_true_ends": ("ariadne", {"mask": "learned", "endpoints": "ground_truth"}),
    "ariadne_given_mask": ("ariadne", {"mask": "ground_truth", "endpoints": "ground_truth", "bands": 3}),
    "ariadne_learned_matching": ("ariadne", {"mask": "learned", "endpoints": "detector", "choose": "matching"}),
    "ariadne_every_true_end_matching": ("ariadne", {"mask": "ground_truth", "endpoints": "ground_truth_every_cable",
                                                    "bands": 3, "choose": "matching"}),
    "ariadne_every_true_end": ("ariadne", {"mask": "ground_truth", "endpoints": "ground_truth_every_cable",
                                           "bands": 3}),
    "ariadne_learned_mask_every_true_end": ("ariadne", {"mask": "learned", "endpoints": "ground_truth_every_cable"}),
    "ariadne_learned_length": ("ariadne", {"mask": "learned", "endpoints": "detector", "choose": "length",
                                           "rope_length_px": "frame"}),
    "ariadne_every_true_end_length": ("ariadne", {"mask": "ground_truth", "endpoints": "ground_truth_every_cable",
                                                  "bands": 3, "choose": "length", "rope_length_px": "frame"}),
}
"""Row name -> (registered perception, its params); ``rope_length_px: frame`` is each frame's own rope length (the
length of its projected vertex path: what a rig that knows its rope and camera knows), the component built per frame."""

ENDS_ONLY = ("dlo_endpoints",)
"""Rows scored on their end points only (a detector's percept is two points and their boxes, no rope mask)."""


def _camera(width: int, height: int) -> Any:
    from manipipe.core.camera import CameraModel

    return CameraModel(width=width, height=height, fx=100.0, fy=100.0, cx=width / 2, cy=height / 2,
                       world_from_camera=np.eye(4))


def observation(frame: Any) -> Any:
    """The frame as an observation whose ground truth holds the rope's vertices (an identity camera, depth 1).

    Its ``extras['other_cable_ends_px']`` are the other cables' end points (none in a version-1 dataset).
    """
    from manipipe.core.types import CameraImage, GroundTruth, Observation

    height, width = frame.rgb.shape[:2]
    camera = _camera(width, height)
    world = np.column_stack([(frame.path[:, 0] - camera.cx) / camera.fx, (frame.path[:, 1] - camera.cy) / camera.fy,
                             np.ones(len(frame.path))])
    others = frame.other_ends if frame.other_ends is not None else np.zeros((0, 2))
    return Observation(images={"top": CameraImage(rgb=frame.rgb, camera=camera)},
                       ground_truth=GroundTruth(cable_vertices=world, cable_mask=frame.rope,
                                                object_masks={"cable": frame.cables & ~frame.rope},
                                                extras={"other_cable_ends_px": others}))


def _dense(path: np.ndarray, step: float = 0.5) -> np.ndarray:
    pieces = [path[:1]]
    for a, b in itertools.pairwise(path):
        count = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        pieces.append(a + np.outer(np.arange(1, count + 1) / count, b - a))
    return np.vstack(pieces)


def scores(percept: Any, frame: Any, *, ends_only: bool = False) -> dict[str, float | bool | None]:
    """IoU, path error and end-point error of one percept against the frame's labels (the last alone: ``ends_only``)."""
    from scipy.spatial import cKDTree

    if not percept.found or percept.mask is None or percept.path is None:
        return {"found": False, "iou": None if ends_only else 0.0}
    if ends_only:
        return {"found": True, "iou": None, "path_error_px": None, "endpoint_error_px": _end_error(percept.path, frame)}
    union = np.logical_or(percept.mask, frame.rope).sum()
    iou = float(np.logical_and(percept.mask, frame.rope).sum() / union) if union else 0.0
    truth, found = _dense(frame.path), _dense(percept.path)
    path_error = 0.5 * (float(cKDTree(truth).query(percept.path)[0].mean())
                        + float(cKDTree(found).query(frame.path)[0].mean()))
    return {"found": True, "iou": iou, "path_error_px": path_error,
            "endpoint_error_px": _end_error(percept.path, frame)}


def _end_error(path: np.ndarray, frame: Any) -> float:
    """The mean distance of a path's two ends from the rope's, best pairing."""
    ends = np.array([path[0], path[-1]])
    return float(min(np.linalg.norm(ends - frame.endpoints, axis=1).mean(),
                     np.linalg.norm(ends[::-1] - frame.endpoints, axis=1).mean()))


def _build(name: str, params: dict[str, Any]) -> Any:
    from manipipe.registry import get_registry

    return get_registry().build("perception", name, params)


def _for_frame(row: str, frame: Any) -> Any:
    """The component of ``row`` for ``frame``: its own rope length put in where the params ask for it."""
    name, params = COMPONENTS[row]
    if params.get("rope_length_px") == "frame":
        params = {**params, "rope_length_px": float(np.linalg.norm(np.diff(frame.path, axis=0), axis=1).sum())}
    return _build(name, params)


def evaluate(data: Path, components: Sequence[str], *, limit: int | None,
             progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """Every frame x component's scores and time."""
    import cv2
    import torch

    from manipipe.plugins.perception.learned.dataset import DloDataset

    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    frames = DloDataset(data)
    count = len(frames) if limit is None else min(limit, len(frames))
    per_frame = {row for row in components if COMPONENTS[row][1].get("rope_length_px") == "frame"}
    built = {row: _build(*COMPONENTS[row]) for row in components if row not in per_frame}
    rows = []
    for index in range(count):
        frame = frames[index]
        seen = observation(frame)
        for row in components:
            component = built[row] if row in built else _for_frame(row, frame)
            started = time.perf_counter()
            percept = component.perceive(seen, rng=np.random.default_rng(index))
            elapsed = time.perf_counter() - started
            rows.append({"frame": frames.indices[index], "engine": frame.meta.get("engine"),
                         "appearance": frame.meta.get("appearance"), "component": row,
                         "ms": round(1000.0 * elapsed, 2), "size": list(frame.rgb.shape[1::-1]),
                         **scores(percept, frame, ends_only=row in ENDS_ONLY)})
        if progress is not None:
            progress(index + 1, count)
    return rows


def table(rows: list[dict[str, Any]], *, params: dict[str, Any] | None = None) -> str:
    """The Markdown summary: per engine, appearance and component (``params``: what ``--params`` merged in)."""
    merged = f" Every component's params with `{json.dumps(params)}` merged in (`--params`)." if params else ""
    lines = ["# Rope perception on held-out renders", "",
             "Mean [median] per engine, appearance and component; IoU against the manipulated rope's mask (a miss "
             "scores 0); path and end-point errors in pixels over the frames found; time per frame on one core. "
             f"Generated by `benchmarks/dlo_perception.py`.{merged}", "",
             "| engine | appearance | component | frames | found | mask IoU | path error px | end-point error px "
             "| ms per frame |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    keys = sorted({(r["engine"], r["appearance"], r["component"]) for r in rows},
                  key=lambda k: (str(k[0]), str(k[1]), list(COMPONENTS).index(k[2])))
    for engine, look, component in keys:
        group = [r for r in rows if (r["engine"], r["appearance"], r["component"]) == (engine, look, component)]
        found = [r for r in group if r["found"]]

        def stat(given: list[float | None], digits: int = 2) -> str:
            values = [v for v in given if v is not None]
            if not values:
                return "-"
            return f"{np.mean(values):.{digits}f} [{np.median(values):.{digits}f}]"

        lines.append(f"| {engine} | {look} | `{component}` | {len(group)} | {len(found)}/{len(group)} | "
                     f"{stat([r['iou'] for r in group], 3)} | {stat([r['path_error_px'] for r in found])} | "
                     f"{stat([r['endpoint_error_px'] for r in found])} | {stat([r['ms'] for r in group], 1)} |")
    return "\n".join(lines) + "\n"


def figure(frame: Any, component: Any, path: Path) -> None:
    """A Fig. 3-style row for one frame: input, superpixels and walk, mask, the 10 x 16 grid (Ariadne only: panel 2)."""
    import cv2

    from manipipe.plugins.perception.ariadne.perception import AriadnePerception
    from manipipe.plugins.tasks.rope_reshape.dlo.grid import spatial_grid

    seen = observation(frame)
    height, width = frame.rgb.shape[:2]
    panels = [frame.rgb.copy()]
    if isinstance(component, AriadnePerception):
        trace = component.trace(seen, rng=np.random.default_rng(0))
        percept, walk = trace.percept, frame.rgb.copy()
        if trace.graph is not None:  # the graph of the walk's copy, scaled to the frame (working_width_px)
            small = trace.graph.labels
            factor = np.array([width / small.shape[1], height / small.shape[0]])
            labels = cv2.resize(small.astype(np.int32), (width, height), interpolation=cv2.INTER_NEAREST)
            borders = np.zeros(labels.shape, dtype=bool)
            borders[:, 1:] |= labels[:, 1:] != labels[:, :-1]
            borders[1:, :] |= labels[1:, :] != labels[:-1, :]
            walk[borders] = (255, 220, 0)
            if len(trace.nodes) >= 2:
                centres = np.round(trace.graph.centroids[trace.nodes] * factor * 4).astype(np.int32)
                cv2.polylines(walk, [centres], False, (255, 0, 0), 2, cv2.LINE_AA, shift=2)
        panels.append(walk)
    else:
        percept = component.perceive(seen, rng=np.random.default_rng(0))
    mask = np.zeros((height, width, 3), np.uint8)
    grid = np.zeros((height, width, 3), np.uint8)
    if percept.found and percept.mask is not None:
        mask[percept.mask] = 255
        cells = spatial_grid(percept.mask)
        grid = cv2.resize((cells * 255).astype(np.uint8), (width, height), interpolation=cv2.INTER_NEAREST)
        grid = np.repeat(grid[..., None], 3, axis=2)
        if percept.path is not None:
            cv2.polylines(mask, [np.round(percept.path * 4).astype(np.int32)], False, (255, 0, 0), 2, cv2.LINE_AA,
                          shift=2)
    panels += [mask, grid]
    cv2.imwrite(str(path), cv2.cvtColor(np.hstack(panels), cv2.COLOR_RGB2BGR))


def resolution_ceiling(data: Path, *, limit: int | None = None) -> list[dict[str, Any]]:
    """Per frame: the rope-mask IoU of a perfect network at the shipped network's input size, and at twice it."""
    import cv2

    from manipipe.plugins.perception.learned.dataset import DloDataset
    from manipipe.plugins.perception.learned.inference import resolve_weights
    from manipipe.plugins.perception.learned.training import fit_image, fit_matrix, opencv_matrix

    input_size = resolve_weights("", "segmentation").input_size
    frames = DloDataset(data)
    rows = []
    for position in range(len(frames) if limit is None else min(limit, len(frames))):
        frame = frames[position]
        height, width = frame.rope.shape
        row: dict[str, Any] = {"frame": frames.indices[position], "engine": frame.meta.get("engine"),
                               "appearance": frame.meta.get("appearance"), "input_size": list(input_size)}
        for name, factor, labels in (("binary", 1, "binary"), ("area", 1, "area"), ("binary_x2", 2, "binary")):
            size = (input_size[0] * factor, input_size[1] * factor)
            fit = fit_matrix((width, height), size, zoom=1.0, flip_u=False, flip_v=False)
            if labels == "area":  # the coverage of each input pixel, the soft target of mask_labels: area
                target = fit_image(frame.rope.astype(np.float32), fit, size, "area")
            else:  # 1 wherever the sample touches the rope, the target of mask_labels: binary
                target = (fit_image(frame.rope.astype(np.uint8), fit, size, "sampled") > 0).astype(np.float32)
            back = cv2.warpAffine(target, opencv_matrix(fit), (width, height),
                                  flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE) > 0.5
            row[f"iou_{name}"] = float((back & frame.rope).sum() / max(1, (back | frame.rope).sum()))
        rows.append(row)
    return rows


def ceiling_table(rows: list[dict[str, Any]]) -> str:
    """Markdown: the resolution ceiling's mean [min] IoU per engine and appearance."""
    size = rows[0]["input_size"] if rows else ["?", "?"]
    lines = ["# The resolution ceiling of the learned rope mask", "",
             f"A perfect network at the shipped input size ({size[0]}x{size[1]}): its mask target, made from the "
             "true rope mask as the recipe makes it, mapped back to the frame as the logits are (bilinear) and cut at "
             "0.5; IoU against the true mask, mean [min]. `binary` (the shipped recipe, `mask_labels: binary`): 1 "
             "wherever the input pixel's bilinear sample touches the rope; `area` (`mask_labels: area`): the "
             "fraction of the input pixel the rope covers; and `binary` at twice the input's size. Generated by "
             "`benchmarks/dlo_perception.py`.", "",
             f"| engine | look | frames | binary at {size[0]}x{size[1]} (shipped) | area at {size[0]}x{size[1]} | "
             f"binary at {2 * size[0]}x{2 * size[1]} |",
             "| --- | --- | --- | --- | --- | --- |"]
    names = ("iou_binary", "iou_area", "iou_binary_x2")
    for key in sorted({(r["engine"], r["appearance"]) for r in rows}):
        group = [r for r in rows if (r["engine"], r["appearance"]) == key]
        cells = [f"{np.mean([r[k] for r in group]):.3f} [{min(r[k] for r in group):.3f}]" for k in names]
        lines.append(f"| {key[0]} | {key[1]} | {len(group)} | {' | '.join(cells)} |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Score the components on a held-out dataset and write the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="a dataset folder written by perception-data")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--components", nargs="+", default=list(COMPONENTS), choices=list(COMPONENTS))
    parser.add_argument("--limit", type=int, default=None, help="score only the first N frames")
    parser.add_argument("--figures", type=int, default=1,
                        help="Fig. 3-style rows (input, superpixels and walk, mask, grid) of the first N frames of "
                        "each engine and appearance, per component, in OUT/figures/")
    parser.add_argument("--params", type=json.loads, default=None, metavar="JSON",
                        help="params merged into those of every component scored, e.g. '{\"kappa\": 4.0}' (an "
                        "ariadne param: score ariadne rows only with it)")
    parser.add_argument("--no-ceiling", action="store_true", help="skip the resolution ceiling's tables")
    args = parser.parse_args(argv)
    if args.params is not None:
        if not isinstance(args.params, dict):
            parser.error(f"--params: a JSON object of params, got {args.params!r}")
        for row in args.components:
            name, params = COMPONENTS[row]
            COMPONENTS[row] = (name, {**params, **args.params})
    from tqdm import tqdm

    bar = tqdm(desc="perception", unit="frame", file=sys.stderr)

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)

    rows = evaluate(args.data, args.components, limit=args.limit, progress=progress)
    bar.close()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "perception.json").write_text(json.dumps(rows, indent=1) + "\n")
    (args.out / "perception.md").write_text(table(rows, params=args.params))
    if not args.no_ceiling:
        ceiling = resolution_ceiling(args.data, limit=args.limit)
        (args.out / "resolution_ceiling.json").write_text(json.dumps(ceiling, indent=1) + "\n")
        (args.out / "resolution_ceiling.md").write_text(ceiling_table(ceiling))
    if args.figures:
        from manipipe.plugins.perception.learned.dataset import DloDataset

        frames = DloDataset(args.data)
        (args.out / "figures").mkdir(exist_ok=True)
        shown: dict[tuple[Any, Any], int] = {}
        for position in range(len(frames) if args.limit is None else min(args.limit, len(frames))):
            frame = frames[position]
            key = (frame.meta.get("engine"), frame.meta.get("appearance"))
            if shown.get(key, 0) >= args.figures:
                continue
            shown[key] = shown.get(key, 0) + 1
            for row in args.components:
                figure(frame, _for_frame(row, frame),
                       args.out / "figures" / f"{key[0]}-{key[1]}-{frames.indices[position]:06d}-{row}.png")
    print(f"tables: {args.out / 'perception.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
