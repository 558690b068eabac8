"""The ``dqn`` grasp policy: TorchRL deep Q-learning over the grid state (paper Sec. V-E, V-F).

- Network: :class:`~.network.GridQNetwork` (five convolutions with batch normalisation and ReLU,
  one Q-value per grid cell) wrapped in TorchRL's ``QValueActor``; the greedy action is the
  argmax cell (over the state's valid cells when ``valid_actions_only``, through the actor's
  action mask).
- Loss: TorchRL's ``DQNLoss`` (double DQN by default) with a TD(0) estimator at ``gamma``, a
  delayed target network kept by ``SoftUpdate`` or ``HardUpdate``, Adam.
- Replay: TorchRL's ``TensorDictReplayBuffer`` over a ``LazyTensorStorage`` with the pure-PyTorch
  prioritized samplers of :mod:`.replay` (rank-based, as the paper, or proportional). The loss
  writes each sampled item's TD error and reads the importance weights (``priority_weight``); the buffer's
  ``update_tensordict_priority`` hands the new priorities (|TD error|) to the sampler.
- Exploration: epsilon-greedy with the ``rng`` passed to :meth:`act` (never torch's global RNG),
  epsilon from ``config.epsilon`` at the number of learn calls so far.

:meth:`DQNPolicy.state_dict` holds only tensors and plain Python values (network, target network,
optimizer, replay contents, sampler priorities and generator, counters), so checkpoints load with
``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, cast

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Categorical, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss, HardUpdate, SoftUpdate

from manipipe.core.config import ComponentConfig
from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces.policy import GraspPolicy
from manipipe.core.spaces import DiscreteSpace
from manipipe.core.types import State, Transition

from .config import DQNConfig
from .network import GridQNetwork
from .replay import ProportionalPrioritizedSampler, RankBasedPrioritizedSampler

__all__ = ["CHECKPOINT_FORMAT", "DQNPolicy", "resolve_device"]

CHECKPOINT_FORMAT = "manipipe.dqn"
"""The ``format`` entry of a ``dqn`` checkpoint (checked on load)."""
CHECKPOINT_VERSION = 1


def resolve_device(requested: str) -> torch.device:
    """The torch device for ``cpu`` / ``cuda`` / ``auto``.

    Raises:
        InvalidInputError: ``cuda`` was asked for and no CUDA device is available.
    """
    if requested == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if requested == "cuda" and not torch.cuda.is_available():
        raise InvalidInputError("dqn: device 'cuda' was requested but torch sees no CUDA device "
                                "(valid choices: cpu, cuda, auto)")
    return torch.device(requested)


class DQNPolicy(GraspPolicy):
    """Deep Q-network grasp policy (TorchRL ``QValueActor`` + ``DQNLoss`` + prioritized replay)."""

    Config: ClassVar[type[ComponentConfig]] = DQNConfig
    learns: ClassVar[bool] = True

    def __init__(
        self, config: ComponentConfig | Mapping[str, Any] | None = None, *, action_space: DiscreteSpace
    ) -> None:
        super().__init__(config, action_space=action_space)
        self.settings: DQNConfig = cast(DQNConfig, self.config)
        shape = action_space.shape
        if shape is None or len(shape) != 2:
            raise InvalidInputError(
                f"dqn: needs a grid action space (rows, cols), got shape {shape!r}; use a grid representation "
                "such as grid_path")
        self.rows, self.cols = int(shape[0]), int(shape[1])
        self.device = resolve_device(self.settings.device)
        if self.settings.threads is not None:
            torch.set_num_threads(self.settings.threads)
        self._build(self.settings.seed)

    # ------------------------------------------------------------------ construction
    def _build(self, seed: int) -> None:
        """(Re)create network, loss, target updater, optimizer and replay from ``seed``."""
        cfg = self.settings
        self.seed = int(seed)
        devices = [self.device] if self.device.type == "cuda" else []
        with torch.random.fork_rng(devices=devices):
            torch.manual_seed(self.seed)
            self.network = GridQNetwork(cfg, rows=self.rows, cols=self.cols).to(self.device)
        self.actor = QValueActor(
            self.network, in_keys=["observation", "features"] if cfg.input_features else ["observation"],
            spec=Categorical(self.action_space.n),
            action_mask_key="action_mask" if cfg.valid_actions_only else None,
        )
        self.loss_module = DQNLoss(self.actor, loss_function=cfg.loss, delay_value=True, double_dqn=cfg.double_dqn,
                                   action_space="categorical")
        self.loss_module.make_value_estimator(gamma=cfg.gamma)
        self.target_updater: SoftUpdate | HardUpdate = (
            SoftUpdate(self.loss_module, tau=cfg.tau) if cfg.target_update == "soft"
            else HardUpdate(self.loss_module, value_network_update_interval=cfg.hard_update_every))
        self.optimizer = torch.optim.Adam(self.loss_module.parameters(), lr=cfg.learning_rate)
        self.buffer = self._new_buffer()
        self._step = 0
        self._updates = 0
        self._forget_tries()

    def _forget_tries(self) -> None:
        """Clear ``avoid_repeats``' memory: the last state seen and the actions tried in it."""
        self._last_state: bytes | None = None
        self._tried: list[int] = []

    def _new_buffer(self) -> TensorDictReplayBuffer:
        cfg = self.settings
        sampler: RankBasedPrioritizedSampler | ProportionalPrioritizedSampler
        if cfg.replay == "rank":
            sampler = RankBasedPrioritizedSampler(cfg.buffer_size, alpha=cfg.priority_alpha, beta=cfg.priority_beta,
                                                  seed=self.seed)
        else:  # uniform is the proportional rule with alpha = 0 and no importance correction
            uniform = cfg.replay == "uniform"
            sampler = ProportionalPrioritizedSampler(
                cfg.buffer_size, alpha=0.0 if uniform else cfg.priority_alpha,
                beta=0.0 if uniform else cfg.priority_beta, seed=self.seed)
        return TensorDictReplayBuffer(storage=LazyTensorStorage(cfg.buffer_size, device=self.device),
                                      sampler=sampler, priority_key="td_error", batch_size=cfg.batch_size)

    def reseed(self, seed: int) -> None:
        """Re-initialise the network, optimizer and (empty) replay from ``seed`` (a pipeline's derived seed)."""
        self._build(seed)

    # ------------------------------------------------------------------ schedules
    @property
    def step(self) -> int:
        """Learn calls so far (drives epsilon and beta)."""
        return self._step

    @property
    def updates(self) -> int:
        """Gradient updates so far."""
        return self._updates

    @property
    def epsilon(self) -> float:
        """The exploration rate in force now."""
        return self.settings.epsilon.value(self._step)

    @property
    def beta(self) -> float:
        """The importance-sampling exponent in force now (annealed linearly to ``priority_beta_end``)."""
        cfg = self.settings
        if cfg.replay == "uniform":
            return 0.0
        fraction = min(1.0, self._step / cfg.priority_beta_steps)
        return float(cfg.priority_beta + (cfg.priority_beta_end - cfg.priority_beta) * fraction)

    # ------------------------------------------------------------------ acting
    def _grid(self, state: State) -> torch.Tensor:
        values = np.asarray(state.values)
        if values.shape != (self.rows, self.cols):
            raise InvalidInputError(f"{self.registry_name}: state.values has shape {values.shape}, the action "
                                    f"space is a {self.rows}x{self.cols} grid")
        return torch.as_tensor(np.clip(values, 0, 255).astype(np.uint8))

    def _features(self, state: State) -> torch.Tensor:
        """The state's ``input_features`` planes ``(F, rows, cols)``."""
        names = self.settings.input_features
        missing = [name for name in names if name not in state.features]
        if missing:
            have = ", ".join(sorted(state.features)) or "none"
            raise InvalidInputError(f"{self.registry_name}: input_features {missing} are not in the state's features "
                                    f"(the representation gives: {have})")
        planes = [np.asarray(state.features[name], dtype=np.float32) for name in names]
        if any(plane.shape != (self.rows, self.cols) for plane in planes):
            raise InvalidInputError(f"{self.registry_name}: feature planes must be {self.rows}x{self.cols}")
        return torch.as_tensor(np.stack(planes))

    def _inputs(self, state: State) -> dict[str, torch.Tensor]:
        """The network's inputs for one state: the grid and (with input_features) the feature planes."""
        inputs = {"observation": self._grid(state)}
        if self.settings.input_features:
            inputs["features"] = self._features(state)
        return inputs

    def _untried(self, state: State, valid: np.ndarray) -> np.ndarray:
        """``avoid_repeats``: ``valid`` without the actions already tried in this very state (if any remains)."""
        key = np.asarray(state.values).tobytes()
        if key != self._last_state:
            self._last_state, self._tried = key, []
        if not self._tried:
            return valid
        untried = valid.copy()
        untried[self._tried] = False
        return untried if untried.any() else valid

    def _valid(self, state: State) -> np.ndarray:
        """The cells to act among: the state's valid_actions (all cells when it has none or none is valid)."""
        n = self.action_space.n
        if not self.settings.valid_actions_only or state.valid_actions is None:
            return np.ones(n, dtype=bool)
        mask = np.asarray(state.valid_actions).reshape(-1).astype(bool)
        if mask.size != n:
            raise InvalidInputError(f"{self.registry_name}: state.valid_actions has {mask.size} entries, the "
                                    f"action space has {n}")
        return mask if mask.any() else np.ones(n, dtype=bool)

    @torch.no_grad()
    def _forward(self, state: State, valid: np.ndarray | None = None) -> TensorDict:
        self.network.eval()
        mask = self._valid(state) if valid is None else valid
        td = TensorDict({**{k: v[None].to(self.device) for k, v in self._inputs(state).items()},
                         "action_mask": torch.as_tensor(mask)[None].to(self.device)}, batch_size=[1])
        return cast(TensorDict, self.actor(td))

    @torch.no_grad()
    def action_values(self, state: State) -> np.ndarray:
        """The Q-value map phi_Q(s) as a ``(rows, cols)`` array (the network's output, before any action mask)."""
        self.network.eval()
        inputs = {k: v.to(self.device) for k, v in self._inputs(state).items()}
        values = self.network(inputs["observation"], inputs.get("features"))
        return cast(np.ndarray, values.float().cpu().numpy().reshape(self.rows, self.cols))

    def _act(self, state: State, *, rng: np.random.Generator, explore: bool) -> int:
        valid = self._valid(state)
        if self.settings.avoid_repeats:
            valid = self._untried(state, valid)
        if explore and rng.random() < self.epsilon:
            action = int(rng.choice(np.flatnonzero(valid)))
        else:
            action = int(self._forward(state, valid).get("action")[0].item())
        if self.settings.avoid_repeats:
            self._tried.append(action)
        return action

    # ------------------------------------------------------------------ learning
    def _item(self, transition: Transition) -> TensorDict:
        reward = float(transition.reward)
        if not math.isfinite(reward):
            raise InvalidInputError(f"{self.registry_name}: transition reward must be finite, got {reward!r}")
        terminated = bool(transition.terminated)
        done = terminated or bool(transition.truncated)
        # The taken action is valued unmasked (it may be a void grasp); only the bootstrapped max over the
        # next state's actions is masked to its valid cells.
        return TensorDict({
            **self._inputs(transition.state),
            "action_mask": torch.ones(self.action_space.n, dtype=torch.bool),
            "valid_mask": torch.as_tensor(self._valid(transition.state)),
            "demonstration": torch.tensor([transition.info.get("phase") == "demonstration"]),
            "action": torch.tensor(int(transition.action), dtype=torch.int64),
            "next": {
                **self._inputs(transition.next_state),
                "action_mask": torch.as_tensor(self._valid(transition.next_state)),
                "reward": torch.tensor([reward], dtype=torch.float32),
                "terminated": torch.tensor([terminated]),
                "done": torch.tensor([done]),
            },
        }, batch_size=[])

    def _mirrored(self, item: TensorDict) -> list[TensorDict]:
        """``item`` mirrored left-right, up-down and both: grids and masks flipped, the action's cell mapped."""
        rows, cols = self.rows, self.cols
        i, j = divmod(int(item["action"]), cols)
        out = []
        for dims, cell in (((1,), (i, cols - 1 - j)), ((0,), (rows - 1 - i, j)),
                           ((0, 1), (rows - 1 - i, cols - 1 - j))):
            def flip(grid: torch.Tensor, flat: bool = False, dims: tuple[int, ...] = dims) -> torch.Tensor:
                return grid.reshape(rows, cols).flip(dims).reshape(-1) if flat else grid.flip(dims)

            mirrored = item.clone()
            mirrored["observation"] = flip(item["observation"])
            mirrored["valid_mask"] = flip(item["valid_mask"], True)
            mirrored["action"] = torch.tensor(cell[0] * cols + cell[1], dtype=torch.int64)
            mirrored["next", "observation"] = flip(item["next", "observation"])
            mirrored["next", "action_mask"] = flip(item["next", "action_mask"], True)
            out.append(mirrored)
        return out

    def _learn(self, transition: Transition, *, updates: int = 1) -> dict[str, float]:
        """Store the transition, then ``updates`` gradient steps once ``learn_starts`` transitions are stored.

        Returns:
            ``epsilon`` and ``beta`` in force after the step, the buffer size, and when it trained the
            mean ``loss`` and mean ``td_error`` (|target - Q(s, a)|) over the updates.
        """
        item = self._item(transition)
        if self.settings.augment == "mirror":
            self.buffer.extend(torch.stack([item, *self._mirrored(item)]).to(self.device))
        else:
            self.buffer.add(item.to(self.device))
        if transition.info.get("phase") != "plan":  # a planned alternative was not acted: schedules stay
            self._step += 1
        metrics: dict[str, float] = {"epsilon": self.epsilon, "beta": self.beta, "replay_size": float(len(self.buffer))}
        if len(self.buffer) < self.settings.learn_starts or updates <= 0:
            return metrics
        losses, errors = [], []
        for _ in range(updates):
            loss, td_error = self.update()
            losses.append(loss)
            errors.append(td_error)
        metrics.update(loss=float(np.mean(losses)), td_error=float(np.mean(errors)))
        return metrics

    def update(self) -> tuple[float, float]:
        """One gradient update from a prioritized batch; returns (loss, mean |TD error|)."""
        self.network.train()
        sampler = self.buffer.sampler
        assert isinstance(sampler, RankBasedPrioritizedSampler | ProportionalPrioritizedSampler)
        sampler.beta = self.beta
        sample = self.buffer.sample()
        loss = self.loss_module(sample).get("loss")
        if self.settings.demonstration_margin > 0.0 and self.settings.margin_weight > 0.0:
            loss = loss + self.settings.margin_weight * self._margin_loss(sample)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.settings.grad_clip is not None:
            torch.nn.utils.clip_grad_norm_(self.loss_module.parameters(), self.settings.grad_clip)
        self.optimizer.step()
        self.target_updater.step()
        self._updates += 1
        td_error = sample.get("td_error").detach().clamp_min(0.0).sqrt()
        sample.set("td_error", td_error)
        self.buffer.update_tensordict_priority(sample)
        return float(loss.detach()), float(td_error.mean())

    def _margin_loss(self, sample: TensorDict) -> torch.Tensor:
        """DQfD's supervised large-margin loss over the batch's demonstrated transitions (0 when none)."""
        demonstrated = sample.get("demonstration").reshape(-1)
        if not bool(demonstrated.any()):
            return torch.zeros((), device=self.device)
        features = sample.get("features")[demonstrated] if self.settings.input_features else None
        q = self.network(sample.get("observation")[demonstrated], features)
        expert = sample.get("action")[demonstrated].long()
        margins = torch.full_like(q, self.settings.demonstration_margin)
        margins.scatter_(1, expert[:, None], 0.0)
        valid = sample.get("valid_mask")[demonstrated].clone()
        valid.scatter_(1, expert[:, None], True)
        best = torch.where(valid, q + margins, torch.finfo(q.dtype).min).max(dim=1).values
        margin_loss: torch.Tensor = (best - q.gather(1, expert[:, None]).squeeze(1)).mean()
        return margin_loss

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue training exactly: tensors and plain values only.

        Returns:
            ``loss_module`` (online and target network parameters and buffers), ``optimizer``,
            ``target_updater`` (the hard-update counter), ``replay`` (``items``: the stored
            transitions as nested tensor dicts, ``writer``, ``sampler``), ``step``, ``updates``,
            ``seed`` and ``n_actions``.
        """
        size = len(self.buffer)
        items: dict[str, Any] = {}
        if size:
            stored = self.buffer.storage.get(list(range(size)))
            items = cast(dict[str, Any], stored.exclude("index").cpu().to_dict())
        sampler = self.buffer.sampler
        assert isinstance(sampler, RankBasedPrioritizedSampler | ProportionalPrioritizedSampler)
        return {
            "loss_module": {k: v.detach().cpu().clone() for k, v in self.loss_module.state_dict().items()},
            "optimizer": _cpu(self.optimizer.state_dict()),
            "target_updater": {"counter": int(getattr(self.target_updater, "counter", 0))},
            "replay": {"size": size, "items": items, "writer": dict(self.buffer._writer.state_dict()),
                       "sampler": sampler.state_dict()},
            "step": self._step,
            "updates": self._updates,
            "tries": {"last": None if self._last_state is None else list(self._last_state), "tried": list(self._tried)},
            "seed": self.seed,
            "n_actions": self.action_space.n,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict` output.

        Raises:
            InvalidInputError: a malformed state dict, or one made for another action count or network.
        """
        missing = [k for k in ("loss_module", "optimizer", "replay", "step", "updates", "seed") if k not in state]
        if missing:
            raise InvalidInputError(f"{self.registry_name}: state dict lacks {missing}")
        if state.get("n_actions", self.action_space.n) != self.action_space.n:
            raise InvalidInputError(f"{self.registry_name}: state dict is for {state.get('n_actions')!r} actions, "
                                    f"the action space has {self.action_space.n}")
        self._build(int(state["seed"]))
        try:
            self.loss_module.load_state_dict(
                {k: torch.as_tensor(v).to(self.device) for k, v in state["loss_module"].items()})
            self.optimizer.load_state_dict(state["optimizer"])
        except (RuntimeError, KeyError, ValueError, TypeError) as error:
            first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
            raise InvalidInputError(f"{self.registry_name}: the checkpoint's network does not match this "
                                    f"configuration ({first})") from None
        if isinstance(self.target_updater, HardUpdate):
            self.target_updater.counter = int(state.get("target_updater", {}).get("counter", 0))
        replay = state["replay"]
        size = int(replay.get("size", 0))
        if size:
            items = TensorDict.from_dict(replay["items"], batch_size=[size])
            self.buffer.extend(items.to(self.device))
        self.buffer._writer.load_state_dict(dict(replay["writer"]))
        sampler = self.buffer.sampler
        assert isinstance(sampler, RankBasedPrioritizedSampler | ProportionalPrioritizedSampler)
        sampler.load_state_dict(replay["sampler"])
        self._step = int(state["step"])
        self._updates = int(state["updates"])
        tries = state.get("tries", {})
        last = tries.get("last")
        self._last_state = None if last is None else bytes(int(b) for b in last)
        self._tried = [int(a) for a in tries.get("tried", [])]

    def _save(self, path: Path) -> None:
        payload = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "policy": self.registry_name,
                   "config": self.settings.model_dump(mode="json"), "state": self.state_dict()}
        buffer = io.BytesIO()
        torch.save(payload, buffer)
        path.write_bytes(buffer.getvalue())

    def _load(self, path: Path) -> None:
        from manipipe.core.checkpoints import load_torch_file
        from manipipe.core.errors import InputError

        try:
            payload = load_torch_file(Path(path), what="dqn checkpoint")
        except InputError as error:
            raise InvalidInputError(str(error)) from None
        if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
            raise InvalidInputError(f"{path}: not a dqn checkpoint (no format {CHECKPOINT_FORMAT!r} header)")
        if payload.get("version") != CHECKPOINT_VERSION:
            raise InvalidInputError(f"{path}: dqn checkpoint version {payload.get('version')!r}, this manipipe reads "
                                    f"version {CHECKPOINT_VERSION}")
        self.load_state_dict(payload["state"])


def _cpu(value: Any) -> Any:
    """``value`` with every tensor moved to the CPU (nested dicts and lists)."""
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().clone()
    if isinstance(value, dict):
        return {k: _cpu(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return type(value)(_cpu(v) for v in value)
    return value
