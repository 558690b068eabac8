"""How much of a grasp cell's outcome does the paper's grid state determine? A simulator measurement.

Usage (from the repository root)::

    .venv/bin/python benchmarks/dqn_grid_ambiguity.py --out benchmarks/results/dqn_mujoco --states 24
    .venv/bin/python benchmarks/dqn_grid_ambiguity.py --out /tmp/x --quick

The DQN sees only the 10 x 16 grid (background, target, rope, overlap). Many rope configurations
give the same grid, and a grasp on the same cell of each moves a different part of a different
rope. This script takes states from the ``paper`` protocol's scenarios (the initial rope, or the
rope after up to ``--walk`` random grasps on it), and for each finds *grid twins*: the same rope
turned by up to ``--turn`` degrees and shifted by up to ``--shift`` metres (both scaled by one
factor drawn from 0.2-1), laid back on the table
(a reset from that shape) and kept only when its grid state is exactly the original's. Every cell
showing rope is then simulated from every twin (the pipeline's own step, rolled back), giving an
outcome matrix ``R[twin, cell]`` (the Eq. 3 reward and rho after the step) per state.

Reported, over states (and beside a random pick's):

* ``greedy``: the mean best outcome when the rope itself is known (the one-step greedy ceiling);
* ``grid_best``: the best a policy that sees only the grid can do, leave-one-out: for each twin,
  the cell with the best mean outcome over the *other* twins, scored on this twin;
* the best-cell agreement: how often that grid-only pick is this twin's best cell;
* the share of the random-to-greedy gap a grid-only policy recovers.

If ``grid_best`` is close to ``greedy``, the grid carries what the cell choice needs and the DQN's
shortfall is learning; if it is close to random, no learner of the grid state can reach the ceiling.
Results land as ``NAME.md`` / ``NAME.json`` under ``--out``, one JSON line per state in
``NAME.jsonl`` as it goes (a rerun with the same arguments skips the states already there).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "examples" / "dlo_reshape_dqn.yaml"
QUICK = ["task.params.scene.rope.segments=10", "task.params.scene.camera.width=128",
         "task.params.scene.camera.height=80"]
SUCCESS = 0.9


def outcome_matrix(pipeline: Any, scenario: Any, points: np.ndarray, twins: int, rng: np.random.Generator, *,
                   shift: float, turn: float, tries: int) -> dict[str, Any] | None:
    """The twins of the rope laid along ``points`` and every rope cell's outcome from each.

    Returns:
        ``{"values", "cells", "reward": [[...]], "rho": [[...]], "tries", "twins"}`` or None when the
        original shape cannot be laid again (it leaves the table).
    """
    from manipipe.core.errors import InputError
    from manipipe.core.simulated_model import SimulatedTransitionModel
    from manipipe.core.types import Scenario, ShapeGoal

    model = SimulatedTransitionModel(pipeline.stepper)

    def lay(shape: np.ndarray) -> Any:
        initial = ShapeGoal(name="twin", points=shape)
        try:
            return pipeline.reset(Scenario(name=scenario.name, goal=scenario.goal, initial=initial,
                                           seed=scenario.seed))[2]
        except InputError:
            return None

    base = lay(points)
    if base is None or base.valid_actions is None or not base.valid_actions.any():
        return None
    cells = [int(a) for a in np.flatnonzero(base.valid_actions)]
    rewards: list[list[float]] = []
    rhos: list[list[float]] = []

    def simulate(state: Any) -> None:  # every rope cell from the scene as laid (each step rolled back)
        predictions = [model.predict(state, cell) for cell in cells]
        rewards.append([float(p.reward) for p in predictions])
        rhos.append([float(p.metrics.get("rho_after", float("nan"))) for p in predictions])

    simulate(base)
    centre = points.mean(axis=0)
    attempts = 0
    while len(rewards) < twins + 1 and attempts < tries:
        attempts += 1
        scale = float(rng.uniform(0.2, 1.0))  # small and large moves alike: the small ones keep the grid more often
        angle = math.radians(scale * float(rng.uniform(-turn, turn)))
        rotation = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
        shape = (points - centre) @ rotation.T + centre + scale * rng.uniform(-shift, shift, size=2)
        state = lay(shape)
        if state is not None and np.array_equal(state.values, base.values):
            simulate(state)
    return {"values": base.values.tolist(), "cells": cells, "reward": rewards, "rho": rhos, "tries": attempts,
            "twins": len(rewards) - 1}


def state_statistics(matrix: np.ndarray) -> dict[str, float] | None:
    """Greedy, grid-only (leave-one-out) and random outcomes of one state's ``R[twin, cell]``; None for < 2 twins."""
    configurations = matrix.shape[0]
    if configurations < 2:
        return None
    greedy = float(matrix.max(axis=1).mean())
    random = float(matrix.mean())
    picks, agree = [], []
    for c in range(configurations):
        others = np.delete(matrix, c, axis=0).mean(axis=0)
        pick = int(np.argmax(others))
        picks.append(float(matrix[c, pick]))
        agree.append(float(matrix[c, pick] >= matrix[c].max() - 1e-9))
    spread_within = float(matrix.std(axis=0).mean())  # a cell's outcome over twins
    spread_across = float(matrix.std(axis=1).mean())  # the cells' outcomes on one rope
    return {"greedy": greedy, "grid_best": float(np.mean(picks)), "random": random,
            "agreement": float(np.mean(agree)), "random_agreement": float(np.mean(
                [np.mean(matrix[c] >= matrix[c].max() - 1e-9) for c in range(configurations)])),
            "spread_within": spread_within, "spread_across": spread_across}


def success_statistics(rho: np.ndarray) -> dict[str, float] | None:
    """How often each choice reaches rho > 0.9 in one step (among states where the greedy one can)."""
    configurations = rho.shape[0]
    if configurations < 2:
        return None
    greedy = float((rho.max(axis=1) > SUCCESS).mean())
    grid = []
    for c in range(configurations):
        pick = int(np.argmax(np.delete(rho, c, axis=0).mean(axis=0)))
        grid.append(float(rho[c, pick] > SUCCESS))
    return {"greedy": greedy, "grid_best": float(np.mean(grid)), "random": float((rho > SUCCESS).mean())}


def collect(args: argparse.Namespace, journal: Path) -> list[dict[str, Any]]:
    """Run (or resume) the measurement, one journal line per state."""
    from tqdm import tqdm

    from manipipe.core.pipeline import Pipeline
    from manipipe.core.protocols import evaluation_scenarios
    from manipipe.core.spec import load_spec

    done = [json.loads(line) for line in journal.read_text().splitlines()] if journal.exists() else []
    overrides = [f"simulator.plugin={args.simulator}", f"seed={args.seed}", *(QUICK if args.quick else [])]
    resolved = load_spec(SPEC, overrides=overrides)
    pipeline = Pipeline(resolved)
    settings = resolved.spec.evaluate
    assert settings is not None
    scenarios = evaluation_scenarios(pipeline, settings, "paper")
    rng = np.random.default_rng(args.seed)
    plan = [(i % len(scenarios), int(rng.integers(0, args.walk + 1)), int(rng.integers(2**31)))
            for i in range(args.states)]
    try:
        with tqdm(total=len(plan), initial=len(done), desc="grid twins", unit="state") as bar:
            for index, (which, walk, seed) in enumerate(plan):
                if index < len(done):
                    continue
                started = time.perf_counter()
                scenario = scenarios[which]
                step_rng = np.random.default_rng(seed)
                observation, _, state = pipeline.reset(scenario)
                for _ in range(walk):
                    if state.valid_actions is None or not state.valid_actions.any():
                        break
                    action = int(step_rng.choice(np.flatnonzero(state.valid_actions)))
                    observation, _, state, _ = pipeline.act(state, action)
                truth = observation.ground_truth
                record: dict[str, Any] = {"index": index, "scenario": scenario.name, "walk": walk}
                if truth is not None and truth.cable_vertices is not None:
                    found = outcome_matrix(pipeline, scenario, np.asarray(truth.cable_vertices)[:, :2], args.twins,
                                           step_rng, shift=args.shift, turn=args.turn, tries=args.tries)
                    if found is not None:
                        record.update(found)
                record["wall_s"] = time.perf_counter() - started
                with journal.open("a") as handle:
                    handle.write(json.dumps(record) + "\n")
                done.append(record)
                bar.update(1)
    finally:
        pipeline.close()
    return done


def summarise(records: list[dict[str, Any]], args: argparse.Namespace) -> tuple[str, dict[str, Any]]:
    """The Markdown table and the JSON summary of the journal."""
    rewards = [s for r in records if "reward" in r and (s := state_statistics(np.asarray(r["reward"]))) is not None]
    successes = [s for r in records if "rho" in r and (s := success_statistics(np.asarray(r["rho"]))) is not None]
    keys = ["greedy", "grid_best", "random", "agreement", "random_agreement", "spread_within", "spread_across"]
    mean = {k: float(np.mean([s[k] for s in rewards])) if rewards else float("nan") for k in keys}
    success = {k: float(np.mean([s[k] for s in successes])) if successes else float("nan")
               for k in ["greedy", "grid_best", "random"]}
    gap = mean["greedy"] - mean["random"]
    recovered = (mean["grid_best"] - mean["random"]) / gap if gap > 0 else float("nan")
    twins = [r["twins"] for r in records if "twins" in r]
    cells = [len(r["cells"]) for r in records if "cells" in r]
    data = {"simulator": args.simulator, "seed": args.seed, "states": len(records), "measured": len(rewards),
            "twins_median": float(np.median(twins)) if twins else 0.0,
            "cells_median": float(np.median(cells)) if cells else 0.0, "shift_m": args.shift, "turn_deg": args.turn,
            "walk": args.walk, "reward": mean, "recovered": recovered, "one_step_success": success,
            "wall_s": float(sum(r.get("wall_s", 0.0) for r in records))}
    lines = [
        "# Does the grid state tell which cell to grasp? (`benchmarks/dqn_grid_ambiguity.py`)", "",
        f"{args.simulator}, seed {args.seed}: {len(rewards)} states of the `paper` protocol's scenarios (the initial "
        f"rope or the rope after up to {args.walk} random grasps), each with a median of {data['twins_median']:.0f} "
        f"grid twins (the same rope turned <= {args.turn:g} deg and shifted <= {args.shift:g} m, kept when its grid "
        f"state is exactly the original's) and every rope cell (median {data['cells_median']:.0f}) simulated from "
        f"each; {data['wall_s'] / 60:.0f} min.", "",
        "| pick | mean Eq. 3 reward of the step | the twin's best cell picked | one step to rho > 0.9 |",
        "| --- | --- | --- | --- |",
        f"| the best cell of the rope as it lies (greedy, knows the rope) | {mean['greedy']:.2f} | 100% | "
        f"{success['greedy']:.1%} |",
        f"| the best cell of the grid (mean over the other twins: the best any grid-only policy can do) | "
        f"{mean['grid_best']:.2f} | {mean['agreement']:.1%} | {success['grid_best']:.1%} |",
        f"| a random rope cell | {mean['random']:.2f} | {mean['random_agreement']:.1%} | {success['random']:.1%} |",
        "",
        f"A grid-only pick recovers {recovered:.0%} of the reward gap between a random and the greedy pick. "
        f"A cell's reward varies by {mean['spread_within']:.2f} (std) over the twins of one grid, against "
        f"{mean['spread_across']:.2f} between the cells of one rope.",
    ]
    return "\n".join(lines) + "\n", data


def main(argv: Sequence[str] | None = None) -> int:
    """Measure (or resume), then write NAME.md and NAME.json."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--simulator", default="mujoco", choices=["mujoco", "pybullet"])
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--states", type=int, default=24)
    parser.add_argument("--twins", type=int, default=4, help="grid twins per state besides the original")
    parser.add_argument("--tries", type=int, default=60, help="perturbed ropes tried per state")
    parser.add_argument("--shift", type=float, default=0.02, help="largest shift of a twin (m; 5 cm cells)")
    parser.add_argument("--turn", type=float, default=5.0, help="largest turn of a twin (degrees)")
    parser.add_argument("--walk", type=int, default=3, help="most random grasps before a state is taken")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 10-segment rope, small camera")
    parser.add_argument("--name", default="grid_ambiguity")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    records = collect(args, args.out / f"{args.name}.jsonl")
    markdown, data = summarise(records, args)
    (args.out / f"{args.name}.md").write_text(markdown)
    (args.out / f"{args.name}.json").write_text(json.dumps(data, indent=2) + "\n")
    print(markdown)
    print(f"table: {args.out / f'{args.name}.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
