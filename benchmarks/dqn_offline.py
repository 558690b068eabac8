"""Can the DQN's network tell a good grasp cell from a bad one? An offline test on recorded demonstrations.

Usage (from the repository root, after ``benchmarks/dqn_variants.py`` recorded the logs)::

    .venv/bin/python benchmarks/dqn_offline.py --train LOG [LOG ...] --test LOG --out benchmarks/results/dqn_mujoco
    .venv/bin/python benchmarks/dqn_offline.py --train LOG --test LOG --out /tmp/x --diagnose --policy RUN/policy.ckpt

The oracle demonstrator executes many candidate grasps from each state in the simulator before it
acts, so every recorded demonstration step carries the real outcome (the Eq. 3 reward) of several
cells of the same state. Each network variant (the ``dqn``'s ``GridQNetwork`` with the variant's
params) is regressed on the rewards of the training logs' (state, cell) pairs, then asked, for every
state of the test log (another seed: other rope shapes and target placements) with at least three
simulated cells, which of them is best. Reported: how often its pick is the best cell, and the
regret (best reward minus the reward of its pick) beside a random pick's. This measures suspect 4
(what the network can see) apart from everything else the learning loop does.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from manipipe.plugins.tasks.rope_reshape.features import FEATURE_PLANES

ROOT = Path(__file__).resolve().parents[1]
FEATURES = list(FEATURE_PLANES["release_offset"])  # the planes every grid_path state carries
LANDING = ["landing_background", "landing_target", "landing_rope", "landing_overlap"]
"""Offline-only planes derived from a recorded state: at each rope cell, one-hot, what the cell its grasp
is released on shows (0 background, 1 target only, 2 rope only, 3 overlap): where the grasped part lands."""
VARIANTS: dict[str, dict[str, Any]] = {
    "paper": {},
    "dilated+coord": {"dilations": [1, 2, 4, 8, 1], "coord_channels": True},
    "kernel5": {"kernel_size": 5},
    "release": {"input_features": FEATURES},
    "release+dilated+coord": {"input_features": FEATURES, "dilations": [1, 2, 4, 8, 1], "coord_channels": True},
    "release+landing": {"input_features": FEATURES + LANDING},
    "release+landing+kernel5": {"input_features": FEATURES + LANDING, "kernel_size": 5},
    "drag": {"input_features": ["drag_gain"]},
    "release+drag": {"input_features": [*FEATURES, "drag_gain"]},
    "drag+skip": {"input_features": ["drag_gain"], "feature_skip": 0.0},
    "drag+skip10": {"input_features": ["drag_gain"], "feature_skip": 10.0},
    "percell": {"input_features": ["drag_gain", *FEATURES, *LANDING], "kernel_size": 1},
    "narrow": {"channels": 8},
}
"""``percell``: five 1x1 convolutions, so a cell's value depends on that cell's inputs alone (the drag plane,
the release offsets and what the release cell shows): the most constrained function of those planes."""


def landing_planes(values: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """The :data:`LANDING` planes of a grid state, from its ``release_drow`` / ``release_dcol`` planes."""
    rows, cols = values.shape
    planes = np.zeros((len(LANDING), rows, cols), dtype=np.float32)
    for i, j in zip(*np.nonzero(values >= 2), strict=True):
        ri = min(max(i + int(np.rint(offsets[0, i, j] * rows)), 0), rows - 1)
        rj = min(max(j + int(np.rint(offsets[1, i, j] * cols)), 0), cols - 1)
        planes[int(values[ri, rj]), i, j] = 1.0
    return planes


def samples(path: Path) -> list[dict[str, Any]]:
    """Every recorded (state, cell, reward) of a demonstration log, acted and planned.

    Each item's ``planes`` holds, by name, the state's recorded feature planes (the :data:`FEATURES`, and
    ``drag_gain`` in a log recorded with ``grid_path``'s ``drag_outcome``), then the :data:`LANDING` planes.
    """
    from manipipe.core.checkpoints import from_safe, read_checkpoint

    episodes = from_safe(read_checkpoint(path)["episodes"])
    out = []
    for episode in episodes:
        for step in episode["steps"]:
            for item in [*step["planned"], *([step["acted"]] if step["acted"] is not None else [])]:
                state = item["state"]
                values = np.asarray(state["values"])
                planes = {name: np.asarray(plane, dtype=np.float32) for name, plane in state["features"].items()}
                offsets = np.stack([planes[f] for f in FEATURES])
                planes |= dict(zip(LANDING, landing_planes(values, offsets), strict=True))
                out.append({"values": values, "valid": np.asarray(state["valid"], dtype=bool), "planes": planes,
                            "action": int(item["action"]), "reward": float(item["reward"]),
                            "next_values": np.asarray(item["next_state"]["values"])})
    return out


def hindsight(items: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each outcome relabelled with the shape it reached as its target (HER's "final" goal; ``--hindsight``).

    The paper suggests HER as the next improvement (Sec. VII). Under the projection release the
    relabelling is consistent: the grasped key point, projected on the path of the rope it moved, is
    released about where it landed. The relabelled state is ``2 M_t + M_t+1`` and its reward Eq. 3 at
    rho' = 1 (``reshaping_reward``: 2k). An outcome that left the grid unchanged gives none. Feature
    planes are not relabelled (they need the paths, which the logs do not keep): zeros.
    """
    from manipipe.plugins.tasks.rope_reshape.dlo.state import reshaping_reward

    out = []
    for item in items:
        rope, reached = (item["values"] >= 2).astype(np.uint8), (item["next_values"] >= 2).astype(np.uint8)
        if np.array_equal(rope, reached):
            continue
        values = 2 * rope + reached
        cell = divmod(item["action"], values.shape[1])
        out.append({**item, "values": values, "planes": {k: np.zeros_like(v) for k, v in item["planes"].items()},
                    "reward": reshaping_reward(values, cell, 3 * reached)})
    return out


def mirrored(items: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The items and their three mirror images (rows flipped, columns flipped, both: ``--augment mirror``).

    The scene is mirror-symmetric (an overhead camera centred on the table, isotropic friction, a
    release rule that follows the paths), so a mirrored state's mirrored cell has the same reward.
    The release offsets change sign along the flipped axis; the distance and landing planes move
    with their cells.
    """
    out = []
    for item in items:
        rows, cols = item["values"].shape
        row, col = divmod(item["action"], cols)
        for flip_rows, flip_cols in ((False, False), (True, False), (False, True), (True, True)):
            def flipped(plane: np.ndarray, flip_rows: bool = flip_rows, flip_cols: bool = flip_cols) -> np.ndarray:
                return np.ascontiguousarray(plane[::-1 if flip_rows else 1, ::-1 if flip_cols else 1])

            planes = {name: flipped(plane) for name, plane in item["planes"].items()}
            planes["release_drow"] = planes["release_drow"] * (-1.0 if flip_rows else 1.0)
            planes["release_dcol"] = planes["release_dcol"] * (-1.0 if flip_cols else 1.0)
            action = (rows - 1 - row if flip_rows else row) * cols + (cols - 1 - col if flip_cols else col)
            valid = flipped(item["valid"].reshape(rows, cols)).ravel()
            out.append({**item, "values": flipped(item["values"]), "valid": valid, "planes": planes,
                        "action": action})
    return out


def stacked(item: dict[str, Any], names: Sequence[str]) -> np.ndarray:
    """The item's planes ``names`` as one ``(F, rows, cols)`` array (a variant's ``input_features``, in order).

    Raises:
        SystemExit: a plane is not in the item (a log recorded without the feature it needs).
    """
    missing = [name for name in names if name not in item["planes"]]
    if missing:
        raise SystemExit(f"the logs' states have no plane {missing[0]!r} (they have {sorted(item['planes'])}); record "
                         "them with the representation's feature that adds it (drag_gain: features: [release_offset, "
                         "drag_outcome])")
    if not names:
        return np.zeros((0, *item["values"].shape), dtype=np.float32)
    return np.stack([item["planes"][name] for name in names]).astype(np.float32)


def groups(items: list[dict[str, Any]], minimum: int = 3) -> list[list[dict[str, Any]]]:
    """Items grouped by state (the same grid), keeping states with at least ``minimum`` distinct cells."""
    by_state: dict[bytes, dict[int, dict[str, Any]]] = {}
    for item in items:
        by_state.setdefault(item["values"].tobytes(), {})[item["action"]] = item
    return [list(cells.values()) for cells in by_state.values() if len(cells) >= minimum]


def fit(config: Any, items: list[dict[str, Any]], *, steps: int, seed: int, lr: float,
        weight_decay: float = 0.0) -> torch.nn.Module:
    """The variant's network regressed on the items' rewards (MSE on the taken cell, Adam at ``lr``).

    ``weight_decay`` > 0: AdamW's decoupled weight decay instead (a regulariser against memorising few states).
    """
    from manipipe.plugins.learners.dqn.network import GridQNetwork

    torch.manual_seed(seed)
    network = GridQNetwork(config, rows=10, cols=16)
    grids = torch.as_tensor(np.stack([i["values"] for i in items]).astype(np.int64))
    features = torch.as_tensor(np.stack([stacked(i, config.input_features) for i in items]))
    actions = torch.as_tensor([i["action"] for i in items])
    rewards = torch.as_tensor([i["reward"] for i in items], dtype=torch.float32)
    optimizer = (torch.optim.AdamW(network.parameters(), lr=lr, weight_decay=weight_decay) if weight_decay > 0
                 else torch.optim.Adam(network.parameters(), lr=lr))
    generator = torch.Generator().manual_seed(seed)
    network.train()
    for _ in range(steps):
        batch = torch.randint(len(items), (128,), generator=generator)
        q = network(grids[batch], features[batch] if config.input_features else None)
        loss = torch.nn.functional.mse_loss(q.gather(1, actions[batch, None]).squeeze(1), rewards[batch])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return network.eval()


@torch.no_grad()
def score(network: torch.nn.Module, config: Any, test: list[list[dict[str, Any]]]) -> dict[str, float]:
    """Best-pick rate and regret of the network on the test states, beside a random pick's regret."""
    best = regrets = random_regrets = 0.0
    for group in test:
        first = group[0]
        q = network(torch.as_tensor(first["values"].astype(np.int64)),
                    torch.as_tensor(stacked(first, config.input_features)) if config.input_features else None)
        rewards = {i["action"]: i["reward"] for i in group}
        pick = max(rewards, key=lambda a: float(q[a]))
        top = max(rewards.values())
        best += rewards[pick] >= top - 1e-9
        regrets += top - rewards[pick]
        random_regrets += top - float(np.mean(list(rewards.values())))
    n = max(1, len(test))
    return {"states": len(test), "best_pick": best / n, "regret": regrets / n, "random_regret": random_regrets / n}


class Ensemble(torch.nn.Module):
    """The mean action values of several fitted networks (``--ensemble``)."""

    def __init__(self, networks: Sequence[torch.nn.Module]) -> None:
        super().__init__()
        self.networks = torch.nn.ModuleList(networks)

    def forward(self, grid: torch.Tensor, features: torch.Tensor | None = None) -> torch.Tensor:
        """The networks' action values, averaged."""
        return torch.stack([network(grid, features) for network in self.networks]).mean(dim=0)


def advantages(items: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The items with each reward minus the mean reward of its state's recorded cells (``--target advantage``)."""
    by_state: dict[bytes, list[float]] = {}
    for item in items:
        by_state.setdefault(item["values"].tobytes(), []).append(item["reward"])
    return [{**item, "reward": item["reward"] - float(np.mean(by_state[item["values"].tobytes()]))}
            for item in items]


def reference_picks(test: list[list[dict[str, Any]]]) -> dict[str, dict[str, float]]:
    """Untrained references on the test states: a random pick, the cell released farthest away, and (in logs
    recorded with ``drag_outcome``) the cell of the largest ``drag_gain``: the drag model's own greedy pick."""
    rules = {"largest release distance": "release_distance", "largest drag gain (the drag model)": "drag_gain"}
    rules = {name: plane for name, plane in rules.items() if test and plane in test[0][0]["planes"]}
    out = {name: {"best_pick": 0.0, "regret": 0.0} for name in ["random pick", *rules]}
    for group in test:
        rewards = np.array([i["reward"] for i in group])
        top = rewards.max()
        out["random pick"]["best_pick"] += float(np.mean(rewards >= top - 1e-9))
        out["random pick"]["regret"] += float(top - rewards.mean())
        for name, plane in rules.items():
            pick = int(np.argmax([group[0]["planes"][plane].reshape(-1)[i["action"]] for i in group]))
            out[name]["best_pick"] += float(rewards[pick] >= top - 1e-9)
            out[name]["regret"] += float(top - rewards[pick])
    n = max(1, len(test))
    return {name: {k: v / n for k, v in numbers.items()} for name, numbers in out.items()}


def exactness(paths: Sequence[Path]) -> dict[str, float]:
    """How exact a match rho > 0.9 needs in the logs' demonstrated states (suspect 5).

    For each acted state: the rope's and the target's cell counts, and the most cells that may
    mismatch (rope cells off the target plus target cells without rope) while rho > 0.9.
    """
    from manipipe.core.checkpoints import from_safe, read_checkpoint

    cells, allowed = [], []
    for path in paths:
        for episode in from_safe(read_checkpoint(path)["episodes"]):
            for step in episode["steps"]:
                if step["acted"] is None:
                    continue
                values = np.asarray(step["acted"]["state"]["values"])
                rope, target = int((values >= 2).sum()), int(((values == 1) | (values == 3)).sum())
                fits = [rope + target - 2 * o for o in range(min(rope, target) + 1)
                        if o / max(1, rope + target - o) > 0.9]
                cells.append(rope)
                allowed.append(max(fits) if fits else 0)
    return {"states": len(cells), "rope_cells_median": float(np.median(cells)),
            "rope_cells_p10": float(np.percentile(cells, 10)), "rope_cells_p90": float(np.percentile(cells, 90)),
            "exact_match_needed": float(np.mean(np.array(allowed) == 0))}


@torch.no_grad()
def score_policy(checkpoint: Path, test: list[list[dict[str, Any]]]) -> dict[str, float]:
    """A trained ``dqn`` (its ``policy.ckpt``) asked the same question as the regressed networks."""
    from manipipe.core.spaces import DiscreteSpace
    from manipipe.core.types import State
    from manipipe.plugins.learners.dqn.policy import DQNPolicy

    payload = torch.load(checkpoint, map_location="cpu", weights_only=True)
    policy = DQNPolicy(payload["config"], action_space=DiscreteSpace.grid(10, 16))
    policy.load(checkpoint)
    best = 0.0
    for group in test:
        first = group[0]
        state = State(values=first["values"], valid_actions=first["valid"],
                      features=dict(first["planes"]))
        q = policy.action_values(state).reshape(-1)
        rewards = {i["action"]: i["reward"] for i in group}
        pick = max(rewards, key=lambda a: float(q[a]))
        best += rewards[pick] >= max(rewards.values()) - 1e-9
    return {"states": len(test), "best_pick": best / max(1, len(test))}


def diagnose(args: argparse.Namespace) -> int:
    """``--diagnose``: the exactness of the logs' states, and trained policies scored on each log."""
    print(json.dumps({"exactness": exactness([*args.train, args.test])}))
    for checkpoint in args.policy:
        for path in [*args.train, args.test]:
            result = score_policy(checkpoint, groups(samples(path)))
            print(json.dumps({"policy": str(checkpoint), "log": path.name, **result}))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Fit every variant on the training logs (3 seeds each), score it on the test log, write the table."""
    from manipipe.plugins.learners.dqn.config import DQNConfig

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=Path, nargs="+", required=True)
    parser.add_argument("--test", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (the paper's DQN: 1e-4)")
    parser.add_argument("--name", default="offline", help="the tables' file name (NAME.md, NAME.json)")
    parser.add_argument("--diagnose", action="store_true",
                        help="train nothing: print how exact a match rho > 0.9 needs in the logs' states, and how "
                        "often each --policy picks the best simulated cell of each log's states")
    parser.add_argument("--policy", type=Path, nargs="*", default=[], help="trained dqn checkpoints (policy.ckpt)")
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--target", default="reward", choices=["reward", "advantage"],
                        help="what is regressed: the Eq. 3 reward, or the reward minus its state's mean over the "
                        "recorded cells (the within-state ranking a dueling head would learn)")
    parser.add_argument("--hindsight", action="store_true",
                        help="also train on every outcome relabelled with the shape it reached as its target (HER, "
                        "which the paper suggests): the paper network and others without input features only")
    parser.add_argument("--weight-decay", type=float, default=0.0,
                        help="AdamW's decoupled weight decay (0: plain Adam, as the DQN): a regulariser")
    parser.add_argument("--ensemble", action="store_true",
                        help="also score the mean of the seeds' networks' action values (an ensemble) per variant")
    parser.add_argument("--augment", default="none", choices=["none", "mirror"],
                        help="mirror: train on every state's three mirror images too (the scene's symmetry)")
    args = parser.parse_args(argv)
    if args.diagnose:
        return diagnose(args)
    if args.hindsight and any(VARIANTS[name].get("input_features") for name in args.variants):
        parser.error("--hindsight: the relabelled states have no feature planes; choose variants without "
                     "input_features (paper, dilated+coord, kernel5)")
    torch.set_num_threads(1)
    train_items = [item for path in args.train for item in samples(path)]
    note = ""
    if args.hindsight:
        relabelled = hindsight(train_items)
        train_items = train_items + relabelled
        note = f" (of them {len(relabelled)} hindsight relabellings: the target is the shape reached)"
    if args.target == "advantage":
        train_items = advantages(train_items)
    if args.augment == "mirror":
        train_items = mirrored(train_items)
    test = groups(samples(args.test))
    rows = []
    for name in args.variants:
        params = VARIANTS[name]
        config = DQNConfig.model_validate(params)
        networks = [fit(config, train_items, steps=args.steps, seed=seed, lr=args.lr, weight_decay=args.weight_decay)
                    for seed in args.seeds]
        scores = [score(network, config, test) for network in networks]
        named = [(name, scores)]
        if args.ensemble:
            named.append((f"{name} (ensemble of {len(networks)})", [score(Ensemble(networks), config, test)]))
        for label, numbers in named:
            row = {"variant": label, "params": params, **{k: [s[k] for s in numbers] for k in numbers[0]}}
            rows.append(row)
            print(f"{label}: best pick {np.mean(row['best_pick']):.1%}, regret {np.mean(row['regret']):.2f} "
                  f"(random {np.mean(row['random_regret']):.2f})", flush=True)
    lines = ["# Offline: which grasp cell is best? (`benchmarks/dqn_offline.py`)", "",
             f"Trained on {len(train_items)} simulated (state, cell, reward) outcomes of "
             f"{', '.join(p.name for p in args.train)}; tested on the {len(test)} states of {args.test.name} with at "
             f"least three simulated cells; regressed on the {args.target}"
             f"{' with every state mirrored three ways' if args.augment == 'mirror' else ''}"
             f"{note}; {args.steps} {'AdamW' if args.weight_decay > 0 else 'Adam'} "
             f"steps at {args.lr:g}"
             f"{f' (weight decay {args.weight_decay:g})' if args.weight_decay > 0 else ''}, "
             f"mean over network seeds "
             f"{args.seeds} [min, max].", "",
             "| network | best cell picked | regret (reward units) | a random pick's regret |",
             "| --- | --- | --- | --- |"]
    for row in rows:
        params = json.dumps(row["params"]) if row["params"] else "(the paper: five 3x3)"
        lines.append(f"| `{row['variant']}` {params} | "
                     f"{np.mean(row['best_pick']):.1%} [{min(row['best_pick']):.1%}, {max(row['best_pick']):.1%}] | "
                     f"{np.mean(row['regret']):.2f} [{min(row['regret']):.2f}, {max(row['regret']):.2f}] | "
                     f"{np.mean(row['random_regret']):.2f} |")
    for name, numbers in reference_picks(test).items():
        lines.append(f"| {name} (no network) | {numbers['best_pick']:.1%} | {numbers['regret']:.2f} | - |")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{args.name}.md").write_text("\n".join(lines) + "\n")
    (args.out / f"{args.name}.json").write_text(json.dumps(rows, indent=2) + "\n")
    print(f"table: {args.out / f'{args.name}.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
