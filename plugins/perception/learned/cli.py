"""``manipipe perception-train RECIPE --out DIR``: train the rope segmenter or end-point detector from a recipe."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

__all__ = ["configure", "run"]


def configure(parser: argparse.ArgumentParser) -> None:
    """The command's arguments."""
    parser.add_argument("recipe", metavar="RECIPE", help="the training recipe (YAML; dataset relative to here)")
    parser.add_argument("--out", type=Path, required=True, help="the run folder: checkpoints, weights, metrics")
    parser.add_argument("--resume", action="store_true", help="continue from the run folder's checkpoint")
    parser.add_argument("-o", dest="overrides", action="append", default=[], metavar="dotted.key=value")


def run(args: argparse.Namespace) -> int:
    """Train; prints the held-out scores and where the weights are."""
    from manipipe.core.spec import load_model_file

    from .training import TrainingRecipe, train

    recipe = load_model_file(args.recipe, TrainingRecipe, overrides=args.overrides)
    summary = train(recipe, base=Path.cwd(), out=args.out, resume=args.resume)
    print(json.dumps(summary.get("held_out", {})))
    print(f"run directory: {args.out}")
    if summary["finished"]:
        print(f"weights: {args.out / 'weights.ckpt'}")
    return 0
