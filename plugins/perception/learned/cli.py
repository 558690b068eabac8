"""``manipipe perception-train RECIPE --out DIR``: train the rope segmenter or end-point detector from a recipe."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

__all__ = ["OVERRIDE_HELP", "configure", "run"]

OVERRIDE_HELP = ("set a value of the file, as in it: -o steps=200, -o 'widths=[8,16]' (YAML values; nested keys "
                 "dotted); repeatable")


def configure(parser: argparse.ArgumentParser) -> None:
    """The command's arguments."""
    parser.add_argument("recipe", metavar="RECIPE", help="the training recipe (YAML; dataset relative to here)")
    parser.add_argument("--out", type=Path, required=True, help="the run folder: checkpoints, weights, metrics")
    parser.add_argument("--resume", action="store_true",
                        help="continue from the run folder's checkpoint (refused when it has none)")
    parser.add_argument("-o", dest="overrides", action="append", default=[], metavar="dotted.key=value",
                        help=OVERRIDE_HELP)


def run(args: argparse.Namespace) -> int:
    """Train; prints the held-out scores and where the weights are (and the resume command when interrupted).

    Raises:
        InputError: a bad recipe, an ``--out`` that cannot take the run folder, ``--resume`` without a
            checkpoint there, a bad dataset or checkpoint.
    """
    from manipipe.core.errors import InputError
    from manipipe.core.rundir import check_output_directory
    from manipipe.core.spec import load_model_file

    from .training import CHECKPOINT, TrainingInterrupted, TrainingRecipe, train

    recipe = load_model_file(args.recipe, TrainingRecipe, overrides=args.overrides, context={"base": Path.cwd()})
    check_output_directory(args.out, option="--out", what="the training run folder")
    checkpoint = args.out / CHECKPOINT
    if args.resume and not checkpoint.is_file():
        raise InputError(f"--out {args.out}: --resume, but there is no checkpoint there ({CHECKPOINT} not found); "
                         "train without --resume to start from step 0")
    try:
        summary = train(recipe, base=Path.cwd(), out=args.out, resume=args.resume)
    except KeyboardInterrupt as stopped:  # in a step (TrainingInterrupted) or before the first one
        words = ["manipipe", "perception-train", args.recipe, "--out", str(args.out),
                 *[w for o in args.overrides for w in ("-o", o)]]
        step = stopped.step if isinstance(stopped, TrainingInterrupted) else None
        if step is None and args.resume:
            kept = "its checkpoint is kept"
        elif step:
            kept = f"the checkpoint of step {step} is kept"
        else:
            print(f"manipipe: interrupted before the first checkpoint: nothing is kept; run it again: "
                  f"{' '.join(shlex.quote(w) for w in words)}", file=sys.stderr, flush=True)
            return 130
        print(f"manipipe: interrupted; {kept}; continue with: {' '.join(shlex.quote(w) for w in [*words, '--resume'])}",
              file=sys.stderr, flush=True)
        return 130
    print(json.dumps(summary.get("held_out", {})))
    print(f"run directory: {args.out}")
    if summary["finished"]:
        print(f"weights: {args.out / 'weights.ckpt'}")
    return 0
