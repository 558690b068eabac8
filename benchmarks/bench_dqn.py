"""The ``dqn`` learner: gradient updates next to a plain TorchRL loop, and training transitions end to end.

Groups (one report table each):

* ``dqn_update``: ``DQNPolicy.update()`` (sample a prioritized batch of 132, ``DQNLoss`` with double
  DQN, Adam step, gradient clipping, ``SoftUpdate``, priority update) with the default config, vs. a
  plain TorchRL script with the same network, loss, optimizer, target updater and replay buffer; the
  same pair at 16 channels (the width effect), with uniform replay (the cost of prioritization), at
  torch's default thread count and, when torch sees a GPU, on CUDA;
* ``dqn_train``: training transitions per second through the real pipeline of
  ``examples/dlo_reshape_dqn.yaml`` on MuJoCo (960x600 camera, 35-segment rope, four updates per
  transition), with the share of the time spent in the learner recorded in ``info``.

The replay holds 500 seeded random transitions (the paper's buffer size): 10x16 grids of levels
0..3, valid actions where the current rope is (levels 2 and 3), the taken action a valid cell, a
reward in [-1, 1], 1 in 15 terminal. The framework stores them with ``policy.learn(transition,
updates=0)``; the plain script builds the same items as one ``TensorDict`` and extends its buffer.
Both networks are initialised from the same torch seed and both samplers from the same seed, so the
prioritized pairs run the same arithmetic: each plain baseline's setup runs a few updates on both
sides and fails unless the losses and the parameters agree.

Threads: torch's intra-op thread count is process-wide, and on a shared 2-core machine OpenMP's
spinning barriers make two threads many times slower than one whenever another process is busy.
Every timed call therefore sets torch's thread count to the benchmark's ``threads`` param (1, except
the ``*_default_threads`` pair, which uses torch's default when this module was imported) and puts
the previous count back afterwards, so no other benchmark sees a change.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from numpy.typing import NDArray

from benchmarks.common import Benchmark, Prepared
from manipipe.plugins.learners.dqn.config import DQNConfig  # pydantic only: no torchrl import

if TYPE_CHECKING:
    from tensordict import TensorDict
    from torchrl.data import TensorDictReplayBuffer
    from torchrl.objectives import DQNLoss, SoftUpdate

    from manipipe.core.pipeline import Pipeline
    from manipipe.core.spec import TrainSpec
    from manipipe.core.types import Transition
    from manipipe.plugins.learners.dqn.policy import DQNPolicy

PACKAGES = ("torch", "torchrl", "tensordict", "mujoco")
"""Distributions whose versions the runner records for this module."""

ROOT = Path(__file__).resolve().parents[1]
SPEC_FILE = ROOT / "examples" / "dlo_reshape_dqn.yaml"

ROWS, COLS = 10, 16
N_ACTIONS = ROWS * COLS
LEVELS = 4
"""State cell values 0..3 (s = 2 M_t + M*)."""
BUFFER_FILL = 500
"""Transitions in the replay before the timed updates (the paper's buffer size)."""
TERMINAL_EVERY = 15
"""About one transition in this many is terminal."""
CHECK_UPDATES = 3
"""Updates each prioritized baseline's setup runs on both sides before comparing them."""
LOSS_TOLERANCE = 1e-5
"""Largest |loss difference| (and parameter difference) the check accepts; on the CPU both are 0.0."""

THREADS = 1
"""torch intra-op threads of every benchmark but the ``*_default_threads`` pair (see the module doc)."""
DEFAULT_THREADS = torch.get_num_threads()
"""torch's thread count when this module was imported (its default: one per core unless set)."""

TRAIN_DEMONSTRATIONS = 4
TRAIN_AUTONOMOUS = 4
TRAIN_TRANSITIONS = TRAIN_DEMONSTRATIONS + TRAIN_AUTONOMOUS
"""Transitions per timed training run (``batch``: the stats are per transition)."""
UPDATES_PER_TRANSITION = 4
"""The example's ``train.updates_per_transition`` (checked)."""
TRAIN_OVERRIDES = (
    f"train.demonstrations={TRAIN_DEMONSTRATIONS}",
    f"train.autonomous={TRAIN_AUTONOMOUS}",
    "policy.params.learn_starts=1",
)
"""Spec overrides of the end-to-end run: a short protocol that trains from its first transition."""

UInt8Array = NDArray[np.uint8]
BoolArray = NDArray[np.bool_]


# ---------------------------------------------------------------------------------------------- threads


@contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """Run the block with ``threads`` torch intra-op threads, then restore the previous count."""
    previous = torch.get_num_threads()
    if previous != threads:
        torch.set_num_threads(threads)
    try:
        yield
    finally:
        if previous != threads:
            torch.set_num_threads(previous)


@contextmanager
def deterministic_cudnn() -> Iterator[None]:
    """Deterministic cuDNN algorithms for the block (so that a CUDA check can ask for equal results)."""
    flags = torch.backends.cudnn.deterministic, torch.backends.cudnn.benchmark
    torch.backends.cudnn.deterministic, torch.backends.cudnn.benchmark = True, False
    try:
        yield
    finally:
        torch.backends.cudnn.deterministic, torch.backends.cudnn.benchmark = flags


def with_threads(func: Callable[[], object], threads: int) -> Callable[[], object]:
    """``func`` wrapped so that each call runs with ``threads`` torch threads (a few µs per call)."""

    def call() -> object:
        with torch_threads(threads):
            return func()

    return call


# ------------------------------------------------------------------------------------------ transitions


@dataclass(frozen=True)
class Transitions:
    """``n`` seeded random transitions, chained (the next state of one is the state of the next)."""

    grids: UInt8Array
    """``(n + 1, ROWS, COLS)`` state grids, levels 0..3."""
    valid: BoolArray
    """``(n + 1, N_ACTIONS)`` valid actions of each grid (its cells at level 2 or 3)."""
    actions: NDArray[np.int64]
    """``(n,)`` taken actions, each a valid cell of its state."""
    rewards: NDArray[np.float32]
    terminated: BoolArray

    @property
    def n(self) -> int:
        """How many transitions."""
        return int(self.actions.size)

    def framework(self) -> list[Transition]:
        """The transitions as manipipe ``Transition``s of ``State``s."""
        from manipipe.core.types import State, Transition

        states = [State(values=self.grids[i], valid_actions=self.valid[i]) for i in range(self.n + 1)]
        return [Transition(state=states[i], action=int(self.actions[i]), reward=float(self.rewards[i]),
                           next_state=states[i + 1], terminated=bool(self.terminated[i]))
                for i in range(self.n)]

    def tensordict(self, device: torch.device) -> TensorDict:
        """The replay items the plain script stores: what ``DQNPolicy`` stores, built in one go.

        The taken action is valued unmasked (all-ones ``action_mask``); the next state's mask
        restricts the bootstrapped max to its valid cells.
        """
        from tensordict import TensorDict

        n = self.n
        grids = torch.from_numpy(self.grids)
        done = torch.from_numpy(self.terminated)[:, None]
        items = TensorDict({
            "observation": grids[:-1],
            "action_mask": torch.ones(n, N_ACTIONS, dtype=torch.bool),
            "action": torch.from_numpy(self.actions),
            "next": {
                "observation": grids[1:],
                "action_mask": torch.from_numpy(self.valid[1:]),
                "reward": torch.from_numpy(self.rewards)[:, None],
                "terminated": done,
                "done": done.clone(),
            },
        }, batch_size=[n])
        return items.to(device)


def make_transitions(rng: np.random.Generator, n: int = BUFFER_FILL) -> Transitions:
    """``n`` random but valid transitions: every state has at least one valid cell and acts in one."""
    grids = rng.integers(0, LEVELS, size=(n + 1, ROWS, COLS)).astype(np.uint8)
    valid = (grids >= 2).reshape(n + 1, N_ACTIONS)
    for i in np.flatnonzero(~valid.any(axis=1)):  # practically never: 160 cells, half of them valid
        grids[i].flat[0] = 2
        valid[i, 0] = True
    actions = np.array([rng.choice(np.flatnonzero(valid[i])) for i in range(n)], dtype=np.int64)
    rewards = rng.uniform(-1.0, 1.0, size=n).astype(np.float32)
    terminated = rng.random(n) < 1.0 / TERMINAL_EVERY
    return Transitions(grids=grids, valid=valid, actions=actions, rewards=rewards, terminated=terminated)


# ------------------------------------------------------------------------------------------ the two sides


DEFAULTS = DQNConfig()
"""The policy's default config (the paper's network, batch and replay)."""


def framework_policy(cfg: DQNConfig, data: Transitions) -> DQNPolicy:
    """A ``DQNPolicy`` of ``cfg`` whose replay holds ``data``, stored through ``learn(..., updates=0)``."""
    from manipipe.core.spaces import DiscreteSpace
    from manipipe.plugins.learners.dqn.policy import DQNPolicy

    policy = DQNPolicy(cfg, action_space=DiscreteSpace.grid(ROWS, COLS))
    for transition in data.framework():
        policy.learn(transition, updates=0)
    return policy


class PlainDQN:
    """The DQN update loop written against TorchRL directly: no manipipe types, checks or schedules.

    The network is ``GridQNetwork`` (the same layers; initialised under ``torch.manual_seed(seed)``
    as the policy initialises its own) in a ``QValueActor`` with an action mask, ``DQNLoss(double_dqn=True,
    delay_value=True)`` with a TD(0) estimator, ``SoftUpdate``, Adam. Prioritized replay uses the
    pure-PyTorch ``RankBasedPrioritizedSampler`` of the plugin (TorchRL's own ``PrioritizedSampler``
    needs compiled segment trees that do not load against this torch) at beta = ``priority_beta_end``
    (where the policy's annealing stands after its 500 learn calls); uniform replay is TorchRL's
    ``RandomSampler`` with no priorities at all.
    """

    def __init__(self, cfg: DQNConfig, data: Transitions, *, prioritized: bool) -> None:
        """Build network, loss, target updater, optimizer and buffer, and store ``data``."""
        from torchrl.data import Categorical, LazyTensorStorage, RandomSampler, TensorDictReplayBuffer
        from torchrl.modules import QValueActor
        from torchrl.objectives import DQNLoss, SoftUpdate

        from manipipe.plugins.learners.dqn.network import GridQNetwork
        from manipipe.plugins.learners.dqn.replay import RankBasedPrioritizedSampler

        self.device = torch.device(cfg.device)
        self.grad_clip = cfg.grad_clip
        self.prioritized = prioritized
        devices = [self.device] if self.device.type == "cuda" else []
        with torch.random.fork_rng(devices=devices):
            torch.manual_seed(cfg.seed)
            self.network = GridQNetwork(cfg, rows=ROWS, cols=COLS).to(self.device)
        actor = QValueActor(self.network, in_keys=["observation"], spec=Categorical(N_ACTIONS),
                            action_mask_key="action_mask")
        self.loss: DQNLoss = DQNLoss(actor, loss_function=cfg.loss, delay_value=True, double_dqn=True,
                                     action_space="categorical")
        self.loss.make_value_estimator(gamma=cfg.gamma)
        self.target: SoftUpdate = SoftUpdate(self.loss, tau=cfg.tau)
        self.optimizer = torch.optim.Adam(self.loss.parameters(), lr=cfg.learning_rate)
        storage = LazyTensorStorage(cfg.buffer_size, device=self.device)
        self.buffer: TensorDictReplayBuffer
        if prioritized:
            sampler = RankBasedPrioritizedSampler(cfg.buffer_size, alpha=cfg.priority_alpha,
                                                  beta=cfg.priority_beta_end, seed=cfg.seed)
            self.buffer = TensorDictReplayBuffer(storage=storage, sampler=sampler, priority_key="td_error",
                                                 batch_size=cfg.batch_size)
        else:
            self.buffer = TensorDictReplayBuffer(storage=storage, sampler=RandomSampler(), batch_size=cfg.batch_size,
                                                 generator=torch.Generator().manual_seed(cfg.seed))
        self.buffer.extend(data.tensordict(self.device))
        self.network.train()

    def update(self) -> tuple[float, float]:
        """Sample, loss, backward, clip, Adam step, soft update, new priorities; returns (loss, mean |TD|)."""
        sample = self.buffer.sample()
        loss = self.loss(sample).get("loss")
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.grad_clip is not None:
            torch.nn.utils.clip_grad_norm_(self.loss.parameters(), self.grad_clip)
        self.optimizer.step()
        self.target.step()
        td_error = sample.get("td_error").detach().clamp_min(0.0).sqrt()  # DQNLoss writes delta ** 2
        if self.prioritized:
            sample.set("td_error", td_error)
            self.buffer.update_tensordict_priority(sample)
        return float(loss.detach()), float(td_error.mean())


def check_same_updates(cfg: DQNConfig, data: Transitions) -> dict[str, Any]:
    """Run ``CHECK_UPDATES`` updates on a fresh policy and a fresh plain loop; fail unless they agree.

    Returns:
        The losses of both sides and the largest loss and parameter differences.
    """
    policy = framework_policy(cfg, data)
    plain = PlainDQN(cfg, data, prioritized=True)
    ours = [policy.update()[0] for _ in range(CHECK_UPDATES)]
    theirs = [plain.update()[0] for _ in range(CHECK_UPDATES)]
    loss_diff = max(abs(a - b) for a, b in zip(ours, theirs, strict=True))
    param_diff = max(float((a.detach() - b.detach()).abs().max())
                     for a, b in zip(policy.loss_module.parameters(), plain.loss.parameters(), strict=True))
    if not (loss_diff <= LOSS_TOLERANCE and param_diff <= LOSS_TOLERANCE):
        raise AssertionError(f"the plain TorchRL loop does not reproduce DQNPolicy.update(): losses {ours} vs "
                             f"{theirs}, largest parameter difference {param_diff:.3g}")
    return {"check_updates": CHECK_UPDATES, "check_losses_framework": ours, "check_losses_plain": theirs,
            "check_max_loss_diff": loss_diff, "check_max_param_diff": param_diff}


def check_same_loss(cfg: DQNConfig, data: Transitions) -> dict[str, Any]:
    """One batch of the plain uniform buffer through both fresh losses: equal, up to float rounding.

    (Uniform draws come from different generators on the two sides, so updates are not comparable;
    the network, the loss and the unit importance weights are.)
    """
    policy = framework_policy(cfg, data)
    plain = PlainDQN(cfg, data, prioritized=False)
    batch = plain.buffer.sample()
    theirs = float(plain.loss(batch.clone()).get("loss").detach())
    weighted = batch.clone()
    weighted.set("priority_weight", torch.ones(batch.batch_size, device=plain.device))
    ours = float(policy.loss_module(weighted).get("loss").detach())
    if not abs(ours - theirs) <= LOSS_TOLERANCE:
        raise AssertionError(f"the plain TorchRL loss differs from DQNPolicy's on the same batch: {ours} vs {theirs}")
    return {"check_loss_framework": ours, "check_loss_plain": theirs, "check_max_loss_diff": abs(ours - theirs)}


# ---------------------------------------------------------------------------------------- update benchmarks


@dataclass(frozen=True)
class Variant:
    """One framework/plain pair of ``dqn_update``."""

    suffix: str
    """Appended to both names: ``dqn_update{suffix}`` and ``dqn_update_plain_torchrl{suffix}``."""
    channels: int = DEFAULTS.channels
    replay: str = DEFAULTS.replay
    device: str = DEFAULTS.device
    threads: int = THREADS
    note: str = ""

    @property
    def config(self) -> DQNConfig:
        """The default ``DQNConfig`` with this variant's channels, replay and device."""
        return DQNConfig(channels=self.channels, replay=self.replay, device=self.device)  # type: ignore[arg-type]

    @property
    def params(self) -> dict[str, Any]:
        """The report's params of both rows."""
        return {"rows": ROWS, "cols": COLS, "batch": DEFAULTS.batch_size, "buffer": BUFFER_FILL,
                "conv_layers": DEFAULTS.conv_layers, "channels": self.channels, "replay": self.replay,
                "device": self.device, "threads": self.threads}

    @property
    def prioritized(self) -> bool:
        """Whether the replay is prioritized (the plain side then uses the rank-based sampler)."""
        return self.replay != "uniform"


def _update_setup(variant: Variant, *, baseline: bool) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        cfg = variant.config
        data = make_transitions(rng)
        info: dict[str, Any] = {"threads": variant.threads, "transitions": data.n}
        with torch_threads(variant.threads):
            if baseline:
                with deterministic_cudnn():
                    info.update(check_same_updates(cfg, data) if variant.prioritized else check_same_loss(cfg, data))
                plain = PlainDQN(cfg, data, prioritized=variant.prioritized)
                func: Callable[[], object] = plain.update
            else:
                policy = framework_policy(cfg, data)
                info.update(replay_size=len(policy.buffer), beta=policy.beta)
                func = policy.update
        return Prepared(with_threads(func, variant.threads), info)

    return setup


def _variants() -> list[Variant]:
    variants = [
        Variant("", note="default config"),
        Variant("_ch16", channels=16, note="16 channels"),
        Variant("_uniform", replay="uniform", note="uniform replay"),
        Variant("_default_threads", threads=DEFAULT_THREADS, note=f"torch's default {DEFAULT_THREADS} thread(s)"),
    ]
    if torch.cuda.is_available():  # otherwise not emitted: there is nothing to time
        variants.append(Variant("_cuda", device="cuda", note="CUDA"))
    return variants


def _update_benchmarks() -> list[Benchmark]:
    out: list[Benchmark] = []
    for v in _variants():
        base = f"dqn_update_plain_torchrl{v.suffix}"
        if v.prioritized:
            plain_replay = "RankBasedPrioritizedSampler, update_tensordict_priority"
            replay = "RankBasedPrioritizedSampler (alpha 0.7, beta 1), |TD| priorities"
        else:
            plain_replay = "TorchRL RandomSampler, no priorities"
            replay = "ProportionalPrioritizedSampler with alpha 0 and beta 0 (uniform), |TD| priorities still written"
        out.append(Benchmark(
            name=base, group="dqn_update", setup=_update_setup(v, baseline=True), params=v.params,
            throughput_items=1, throughput_unit="updates/s",
            description=f"plain TorchRL loop, {v.note}: TensorDictReplayBuffer.sample() ({plain_replay}), DQNLoss "
                        "(double DQN, smooth L1), backward, clip 10, Adam 1e-4, SoftUpdate 0.01"))
        out.append(Benchmark(
            name=f"dqn_update{v.suffix}", group="dqn_update", setup=_update_setup(v, baseline=False),
            params=v.params, baseline=base, throughput_items=1, throughput_unit="updates/s",
            description=f"DQNPolicy.update(), {v.note}: beta from the schedule, a batch from the policy's "
                        f"TensorDictReplayBuffer ({replay}), DQNLoss, Adam, clip, SoftUpdate, loss and TD metrics"))
    return out


# ------------------------------------------------------------------------------------------- end to end


class CallTimer:
    """Wraps named methods of objects (as instance attributes) and adds up the seconds spent in them."""

    def __init__(self) -> None:
        """An empty timer."""
        self.seconds: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self._wrapped: list[tuple[object, str]] = []

    def wrap(self, obj: object, method: str, key: str) -> None:
        """Time ``obj.method`` under ``key`` until :meth:`unwrap`."""
        original = getattr(obj, method)
        self.seconds.setdefault(key, 0.0)
        self.calls.setdefault(key, 0)

        def timed(*args: Any, **kwargs: Any) -> Any:
            started = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                self.seconds[key] += time.perf_counter() - started
                self.calls[key] += 1

        setattr(obj, method, timed)
        self._wrapped.append((obj, method))

    def unwrap(self) -> None:
        """Remove every wrapper (the class's methods show through again)."""
        for obj, method in self._wrapped:
            delattr(obj, method)
        self._wrapped.clear()


@dataclass
class TrainWorld:
    """The example's pipeline, built once, and what a training run needs."""

    pipeline: Pipeline
    policy: DQNPolicy
    """``pipeline.policy``, the learner."""
    spec: TrainSpec
    """The resolved spec's ``train`` section."""
    policy_seed: int
    """The seed the pipeline gave the learner (each run reseeds it with this)."""

    def run(self, timer: CallTimer | None = None) -> tuple[int, int]:
        """A fresh learner (reseeded, empty replay) trained by a fresh ``Trainer``; (transitions, updates)."""
        from manipipe.core.protocols import Trainer

        self.policy.reseed(self.policy_seed)
        trainer = Trainer(self.pipeline, self.spec)
        if timer is not None:
            timer.wrap(trainer.demonstrator, "act", "choose")
        result = trainer.run()
        return result.transitions, self.policy.updates


def build_train_world() -> TrainWorld:
    """``Pipeline(load_spec(examples/dlo_reshape_dqn.yaml, TRAIN_OVERRIDES))``, the camera and rope untouched."""
    from manipipe.core.pipeline import Pipeline
    from manipipe.core.spec import load_spec
    from manipipe.plugins.learners.dqn.policy import DQNPolicy

    resolved = load_spec(SPEC_FILE, overrides=TRAIN_OVERRIDES)
    pipeline = Pipeline(resolved)
    policy = pipeline.policy
    if not isinstance(policy, DQNPolicy):
        raise TypeError(f"{SPEC_FILE.name}: expected the dqn policy, got {type(policy).__name__}")
    if resolved.spec.train is None:
        raise ValueError(f"{SPEC_FILE.name}: the spec has no train section")
    return TrainWorld(pipeline=pipeline, policy=policy, spec=resolved.spec.train, policy_seed=policy.seed)


def profile_run(world: TrainWorld) -> dict[str, Any]:
    """One training run with the learner, the pipeline and the actors timed: where a transition's time goes."""
    timer = CallTimer()
    pipeline = world.pipeline
    timer.wrap(world.policy, "learn", "learn")
    timer.wrap(world.policy, "act", "choose")
    timer.wrap(pipeline.stepper, "act", "pipeline_act")  # every decision step: the trainer's and the lookahead's
    timer.wrap(pipeline.stepper, "reset", "pipeline_reset")
    started = time.perf_counter()
    try:
        transitions, updates = world.run(timer)
    finally:
        timer.unwrap()
    total = time.perf_counter() - started
    seconds = dict(timer.seconds)
    seconds["other"] = max(0.0, total - sum(seconds.values()))
    return {
        "profile_transitions": transitions,
        "profile_updates": updates,
        "profile_total_s": total,
        "profile_seconds": seconds,
        "profile_calls": dict(timer.calls),
        "profile_share": {k: v / total for k, v in seconds.items()},
        "learner_share": seconds["learn"] / total,
        "simulation_perception_share": (seconds["pipeline_act"] + seconds["pipeline_reset"]) / total,
        "ms_per_update_in_training": 1e3 * seconds["learn"] / max(updates, 1),
        "ms_per_pipeline_act": 1e3 * seconds["pipeline_act"] / max(timer.calls["pipeline_act"], 1),
    }


def _train_setup(rng: np.random.Generator) -> Prepared:
    world = build_train_world()
    with torch_threads(THREADS):
        info = profile_run(world)  # also the first (cold) run: torch, MuJoCo and OpenCV warmed up
    if info["profile_transitions"] != TRAIN_TRANSITIONS:
        raise AssertionError(f"the training run made {info['profile_transitions']} transitions, expected "
                             f"{TRAIN_TRANSITIONS}")
    if world.spec.updates_per_transition != UPDATES_PER_TRANSITION:
        raise AssertionError(f"{SPEC_FILE.name}: updates_per_transition is {world.spec.updates_per_transition}, "
                             f"this benchmark's params say {UPDATES_PER_TRANSITION}")
    info.update(threads=THREADS, overrides=list(TRAIN_OVERRIDES))

    def train() -> None:
        transitions, _ = world.run()
        if transitions != TRAIN_TRANSITIONS:
            raise AssertionError(f"the training run made {transitions} transitions, expected {TRAIN_TRANSITIONS}")

    return Prepared(with_threads(train, THREADS), info)


def _train_benchmarks() -> list[Benchmark]:
    return [Benchmark(
        name="dqn_train_transitions", group="dqn_train", setup=_train_setup, batch=TRAIN_TRANSITIONS,
        params={"width": 960, "height": 600, "rows": ROWS, "cols": COLS, "segments": 35,
                "demonstrations": TRAIN_DEMONSTRATIONS, "autonomous": TRAIN_AUTONOMOUS,
                "updates_per_transition": UPDATES_PER_TRANSITION, "batch": DEFAULTS.batch_size, "threads": THREADS},
        throughput_items=1, throughput_unit="transitions/s",
        description="Trainer(pipeline, spec.train).run() of examples/dlo_reshape_dqn.yaml on MuJoCo, learner "
                    "reseeded per run, learn_starts=1: oracle demonstrations then epsilon-greedy DQN acts, "
                    "the decision step (pick and drop, settle, observe, threshold perception, grid_path, reward), "
                    "policy.learn with 4 updates per transition; per transition (info: time shares)")]


def benchmarks() -> list[Benchmark]:
    """Every benchmark of this module, each baseline next to what it is compared with."""
    return [*_update_benchmarks(), *_train_benchmarks()]

