"""The learned cable mask against every cable's true mask, per engine and appearance, for several weights files.

Usage (from the repository root, after ``manipipe perception-data`` wrote the held-out renders)::

    .venv/bin/python benchmarks/dlo_cable_mask.py --data data/dlo_held_out --weights shipped runs/rope/weights.ckpt \
        --refine guided none --out benchmarks/results/dlo_perception/cable_mask_iou.json

``dlo_segmentation`` with ``keep: all`` (every cable piece, not only the largest) runs each weights file
on every frame at its full size (960x600); its mask is scored by IoU against the frame's mask of every
cable (the rope and the other cables: what the network is taught to mark), with each ``--refine`` (the
guided filter under the frame's colour, or the logits bilinearly upsampled). Written: for each weights
file, refinement and ``ENGINE/APPEARANCE``, the mean and the median IoU over the frames, and a Markdown table beside
the JSON.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script: the repository root, as run.py
from benchmarks.dlo_perception import observation  # the perception benchmark's observation of a frame


def cable_mask_iou(data: Path, weights: Sequence[str], *, refines: Sequence[str] = ("guided",),
                   limit: int | None = None) -> dict[str, Any]:
    """``{"WEIGHTS, refine: R": {"ENGINE/APPEARANCE": [mean IoU, median IoU, frames]}}`` over the dataset's frames.

    ``refines``: how the coarse mask is brought to the frame's size (``dlo_segmentation``'s ``refine``).
    """
    from tqdm import tqdm

    from manipipe.plugins.perception.learned.dataset import DloDataset
    from manipipe.plugins.perception.learned.segmentation import DloSegmentationPerception

    frames = DloDataset(data)
    count = len(frames) if limit is None else min(limit, len(frames))
    out: dict[str, Any] = {}
    for name, refine in itertools.product(weights, refines):
        segmenter = DloSegmentationPerception({"weights": name, "keep": "all", "refine": refine})
        scores: dict[str, list[float]] = {}
        for position in tqdm(range(count), desc=f"cable mask {name} ({refine})", unit="frame", file=sys.stderr):
            frame = frames[position]
            percept = segmenter.perceive(observation(frame), rng=np.random.default_rng(0))
            mask = percept.mask if percept.found and percept.mask is not None else np.zeros_like(frame.cables)
            union = int((mask | frame.cables).sum())
            iou = float((mask & frame.cables).sum()) / union if union else 1.0
            key = f"{frame.meta.get('engine')}/{frame.meta.get('appearance')}"
            scores.setdefault(key, []).append(iou)
        out[f"{name}, refine: {refine}"] = {key: [round(float(np.mean(v)), 3), round(float(np.median(v)), 3), len(v)]
                     for key, v in sorted(scores.items())}
    return out


def table(result: dict[str, Any]) -> str:
    """The Markdown table: a row per engine and appearance, a column per weights file (mean [median])."""
    names = list(result)
    keys = sorted({key for scores in result.values() for key in scores})
    lines = ["# The learned cable mask against every cable's true mask (`benchmarks/dlo_cable_mask.py`)", "",
             "IoU at the frame's full size, mean [median] over the frames; `dlo_segmentation` with `keep: all`.", "",
             "| engine/appearance | frames | " + " | ".join(f"`{n}`" for n in names) + " |",
             "| --- | --- | " + " | ".join("---" for _ in names) + " |"]
    for key in keys:
        cells = [f"{result[n][key][0]:.3f} [{result[n][key][1]:.3f}]" if key in result[n] else "-" for n in names]
        frames = next(result[n][key][2] for n in names if key in result[n])
        lines.append(f"| {key} | {frames} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Score each weights file on the dataset; write OUT (JSON) and OUT with ``.md``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="a dataset folder written by perception-data")
    parser.add_argument("--weights", nargs="+", default=["shipped"], help="weights files ('shipped': the package's)")
    parser.add_argument("--out", type=Path, required=True, help="the JSON file to write (its .md beside it)")
    parser.add_argument("--refine", nargs="+", default=["guided"], choices=["guided", "none"],
                        help="how the coarse mask is brought to the frame's size (dlo_segmentation's refine)")
    parser.add_argument("--limit", type=int, default=None, help="score only the first N frames")
    args = parser.parse_args(argv)
    result = cable_mask_iou(args.data, args.weights, refines=args.refine, limit=args.limit)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    args.out.with_suffix(".md").write_text(table(result))
    print(table(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
