"""Prioritized replay samplers, against the equations of Schaul et al. 2016 and through real TorchRL buffers."""

from __future__ import annotations

import copy
import math
import statistics
import time

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from tensordict import TensorDict  # noqa: E402
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer  # noqa: E402
from torchrl.data.replay_buffers.samplers import PrioritizedSampler  # noqa: E402
from torchrl.data.replay_buffers.scheduler import LinearScheduler  # noqa: E402

from manipipe.plugins.learners.dqn.replay import (  # noqa: E402
    PRIORITY_WEIGHT_KEY,
    PrioritizedSamplerBase,
    ProportionalPrioritizedSampler,
    RankBasedPrioritizedSampler,
)

# Twenty distinct priorities in no particular order (rank order != storage order).
PRIOS = [0.9, 0.05, 2.5, 0.3, 1.7, 0.01, 4.0, 0.6, 0.12, 3.1, 0.8, 0.02, 1.2, 0.45, 2.0, 0.07, 5.5, 0.25, 1.0, 0.15]
N = len(PRIOS)
DRAWS_PER_BATCH, BATCHES = 10_000, 20  # 200k item draws
CHI2_LIMIT = 60.0  # 19 degrees of freedom: P(chi2 > 60) ~ 4e-6 for a correct sampler


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """The machine is shared: keep torch to one intra-op thread for this module."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


# --- reference equations, computed independently of the module under test ----------------------------------------


def ref_proportional(prios, alpha, eps=1e-6):
    """P(i) = (|delta_i| + eps)^alpha / sum_k (|delta_k| + eps)^alpha."""
    mass = [(p + eps) ** alpha for p in prios]
    return [m / sum(mass) for m in mass]


def ref_rank(prios, alpha):
    """P(i) = rank(i)^-alpha / sum_r r^-alpha with rank 1 = largest priority (distinct priorities)."""
    order = sorted(range(len(prios)), key=lambda i: -prios[i])
    rank = {i: r + 1 for r, i in enumerate(order)}
    mass = [rank[i] ** -alpha for i in range(len(prios))]
    return [m / sum(mass) for m in mass]


def ref_weights(probs, beta):
    """w_i = (N P(i))^-beta / max_j (N P(j))^-beta."""
    n = len(probs)
    raw = [(n * p) ** -beta for p in probs]
    return [w / max(raw) for w in raw]


def chi2(counts, probs):
    total = sum(counts)
    return sum((c - total * p) ** 2 / (total * p) for c, p in zip(counts, probs, strict=True))


def filled_buffer(sampler, prios, capacity=None, batch_size=132):
    """A TensorDictReplayBuffer over a LazyTensorStorage holding len(prios) items with these priorities."""
    n = len(prios)
    buffer = TensorDictReplayBuffer(
        storage=LazyTensorStorage(capacity or n), sampler=sampler, priority_key="td_error", batch_size=batch_size
    )
    buffer.extend(TensorDict({"obs": torch.arange(n, dtype=torch.float32)}, [n]))
    sampler.update_priority(torch.arange(n), torch.tensor(prios))
    return buffer


def draw_counts(sampler, storage, n=N):
    counts = torch.zeros(n, dtype=torch.long)
    for _ in range(BATCHES):
        index, _ = sampler.sample(storage, DRAWS_PER_BATCH)
        counts += torch.bincount(index, minlength=n)
    return counts.tolist()


SAMPLERS = {
    "proportional-stratified": (ProportionalPrioritizedSampler, {"alpha": 0.6, "stratified": True}),
    "proportional-iid": (ProportionalPrioritizedSampler, {"alpha": 0.6, "stratified": False}),
    "rank-stratified": (RankBasedPrioritizedSampler, {"alpha": 0.7, "stratified": True}),
    "rank-iid": (RankBasedPrioritizedSampler, {"alpha": 0.7, "stratified": False}),
}


def reference(cls, alpha, prios=PRIOS):
    return ref_rank(prios, alpha) if cls is RankBasedPrioritizedSampler else ref_proportional(prios, alpha)


# --- the distribution against the definition ---------------------------------------------------------------------


@pytest.mark.parametrize("name", list(SAMPLERS))
def test_empirical_frequencies_match_definition(name):
    cls, kwargs = SAMPLERS[name]
    sampler = cls(N, seed=1, **kwargs)
    buffer = filled_buffer(sampler, PRIOS)
    expected = reference(cls, kwargs["alpha"])
    assert sampler.probabilities(N).tolist() == pytest.approx(expected, rel=1e-6)

    counts = draw_counts(sampler, buffer.storage)
    total = sum(counts)
    assert chi2(counts, expected) < CHI2_LIMIT
    assert max(abs(c / total - p) for c, p in zip(counts, expected, strict=True)) < 0.005

    # Power: the same draws clearly reject a slightly wrong alpha and, for the rank-based sampler, a wrong ranking.
    assert chi2(counts, reference(cls, kwargs["alpha"] - 0.05)) > 4 * CHI2_LIMIT
    if cls is RankBasedPrioritizedSampler:
        ascending = ref_rank([-p for p in PRIOS], kwargs["alpha"])
        assert chi2(counts, ascending) > 100 * CHI2_LIMIT
    else:
        assert chi2(counts, ref_rank(PRIOS, kwargs["alpha"])) > 10 * CHI2_LIMIT


@pytest.mark.parametrize("name", list(SAMPLERS))
def test_importance_weights_match_definition(name):
    cls, kwargs = SAMPLERS[name]
    beta = 0.45
    sampler = cls(N, beta=beta, seed=2, **kwargs)
    buffer = filled_buffer(sampler, PRIOS)
    expected = ref_weights(reference(cls, kwargs["alpha"]), beta)
    assert sampler.importance_weights(N).tolist() == pytest.approx(expected, rel=1e-6)

    # Small batches too: the normalisation is by the max weight over the buffer, not over the batch.
    for batch in (500, 4, 4, 4, 4, 4, 4):
        index, info = sampler.sample(buffer.storage, batch)
        weight = info[PRIORITY_WEIGHT_KEY]
        assert weight.dtype == torch.float32 and weight.shape == (batch,)
        assert weight.tolist() == pytest.approx([expected[i] for i in index.tolist()], rel=1e-5)


def test_stratified_batches_cover_every_segment():
    """One draw per equal-mass segment: item i appears B*P(i) times up to < 2; i.i.d. batches stray further."""
    batch = 132
    for stratified, within in ((True, True), (False, False)):
        sampler = RankBasedPrioritizedSampler(N, alpha=0.7, stratified=stratified, seed=3)
        buffer = filled_buffer(sampler, PRIOS)
        expected = torch.tensor(ref_rank(PRIOS, 0.7), dtype=torch.float64) * batch
        worst = 0.0
        for _ in range(50):
            index, _ = sampler.sample(buffer.storage, batch)
            worst = max(worst, float((torch.bincount(index, minlength=N) - expected).abs().max()))
        assert (worst < 2.0) is within


def test_stratified_batch_order_is_shuffled():
    sampler = RankBasedPrioritizedSampler(N, alpha=0.7, seed=4)
    buffer = filled_buffer(sampler, PRIOS)
    top = max(range(N), key=lambda i: PRIOS[i])
    first_slots = [int(sampler.sample(buffer.storage, 132)[0][0]) for _ in range(200)]
    # Unshuffled, slot 0 would always hold the top-ranked item; shuffled, it holds it with probability P(top).
    assert 0.05 < first_slots.count(top) / 200 < 0.45


# --- properties that a wrong implementation would break ----------------------------------------------------------


@pytest.mark.parametrize("cls", [ProportionalPrioritizedSampler, RankBasedPrioritizedSampler])
def test_alpha_zero_is_uniform_with_unit_weights(cls):
    sampler = cls(N, alpha=0.0, beta=1.0, seed=5)
    buffer = filled_buffer(sampler, PRIOS)
    assert sampler.probabilities(N).tolist() == pytest.approx([1 / N] * N)
    counts = draw_counts(sampler, buffer.storage)
    assert chi2(counts, [1 / N] * N) < CHI2_LIMIT
    _, info = sampler.sample(buffer.storage, 64)
    assert torch.equal(info[PRIORITY_WEIGHT_KEY], torch.ones(64))


def test_rank_based_invariant_to_monotone_transforms_proportional_is_not():
    transformed = [3.0 * p**2 + 0.5 for p in PRIOS]  # strictly increasing in p
    draws = {}
    for prios in (PRIOS, transformed):
        rank = RankBasedPrioritizedSampler(N, seed=6)
        buffer = filled_buffer(rank, prios)
        draws[tuple(prios)] = (rank.probabilities(N), rank.sample(buffer.storage, 300))
    (p_a, (i_a, w_a)), (p_b, (i_b, w_b)) = draws.values()
    assert torch.equal(p_a, p_b) and torch.equal(i_a, i_b)
    assert torch.equal(w_a[PRIORITY_WEIGHT_KEY], w_b[PRIORITY_WEIGHT_KEY])

    prop_a, prop_b = ProportionalPrioritizedSampler(N), ProportionalPrioritizedSampler(N)
    filled_buffer(prop_a, PRIOS)
    filled_buffer(prop_b, transformed)
    assert float((prop_a.probabilities(N) - prop_b.probabilities(N)).abs().max()) > 0.01


def test_rank_based_ties_share_the_mass_of_their_ranks():
    alpha = 0.7
    sampler = RankBasedPrioritizedSampler(5, alpha=alpha)
    filled_buffer(sampler, [2.0, 3.0, 2.0, 1.0, 2.0])
    mass = [r**-alpha for r in range(1, 6)]
    tied = sum(mass[1:4]) / 3
    expected = [tied, mass[0], tied, mass[4], tied]
    assert sampler.probabilities().tolist() == pytest.approx([m / sum(expected) for m in expected])

    fresh = RankBasedPrioritizedSampler(7)
    filled_buffer(fresh, [1.0] * 7)
    assert fresh.probabilities().tolist() == pytest.approx([1 / 7] * 7)


def test_squared_td_error_option_takes_the_square_root():
    deltas = [0.5 * p for p in PRIOS]
    plain, squared = ProportionalPrioritizedSampler(N), ProportionalPrioritizedSampler(N, squared_td_error=True)
    filled_buffer(plain, deltas)
    filled_buffer(squared, [d**2 for d in deltas])
    assert squared.probabilities().tolist() == pytest.approx(plain.probabilities().tolist(), rel=1e-5)
    assert squared.probabilities().tolist() == pytest.approx(ref_proportional(deltas, 0.6), rel=1e-5)


# --- through TorchRL ---------------------------------------------------------------------------------------------


def test_torchrl_sees_a_prioritized_sampler_that_never_touches_the_trees():
    sampler = RankBasedPrioritizedSampler(10)
    assert isinstance(sampler, PrioritizedSampler)
    for name, member in vars(PrioritizedSampler).items():
        if name.startswith("__") and name not in ("__init__", "__repr__", "__getstate__"):
            continue
        if callable(member) or isinstance(member, property) or hasattr(member, "__get__"):
            assert name in vars(PrioritizedSamplerBase), f"{name} is inherited from TorchRL's PrioritizedSampler"
    assert not hasattr(sampler, "_sum_tree") and not hasattr(sampler, "_min_tree")


def test_buffer_sample_update_cycle():
    capacity, batch = 1000, 132
    sampler = RankBasedPrioritizedSampler(capacity, alpha=0.7, beta=0.5, seed=7)
    buffer = TensorDictReplayBuffer(
        storage=LazyTensorStorage(capacity), sampler=sampler, priority_key="td_error", batch_size=batch
    )
    assert isinstance(buffer.sampler, PrioritizedSampler)
    buffer.extend(TensorDict({"obs": torch.randn(300, 4), "reward": torch.randn(300, 1)}, [300]))
    assert torch.equal(sampler.priorities(300), torch.ones(300, dtype=torch.float64))  # new items: max priority

    sample = buffer.sample()
    assert sample.batch_size == (batch,)
    assert sample["index"].max() < 300  # only the filled part of the storage
    assert torch.equal(sample[PRIORITY_WEIGHT_KEY], torch.ones(batch))  # all tied: uniform, unit weights

    td_error = torch.rand(batch, 1) * 0.5  # DQNLoss's shape [B, 1]; below the max priority 1.0
    sample["td_error"] = td_error
    buffer.update_tensordict_priority(sample)
    index = sample["index"]
    expected = torch.full((capacity,), -1.0).scatter_reduce(0, index, td_error.squeeze(-1), "amax", include_self=False)
    touched = torch.zeros(300, dtype=torch.bool)
    touched[index] = True
    now = sampler.priorities(300)
    assert now[touched].tolist() == pytest.approx(expected[:300][touched].tolist())
    assert torch.all(now[~touched] == 1.0)

    # The updated items now rank below the untouched ones (still at 1.0): non-uniform, weights below 1.
    sample = buffer.sample()
    weight = sample[PRIORITY_WEIGHT_KEY]
    probs = sampler.probabilities(300)
    expected_weights = ref_weights(probs.tolist(), 0.5)
    assert weight.tolist() == pytest.approx([expected_weights[i] for i in sample["index"].tolist()], rel=1e-5)
    assert float(weight.min()) < 1.0


def test_extend_with_td_error_and_new_items_get_the_max_seen():
    sampler = ProportionalPrioritizedSampler(8, seed=8)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(8), sampler=sampler, priority_key="td_error")
    buffer.extend(TensorDict({"obs": torch.zeros(4, 2), "td_error": torch.tensor([0.5, 3.0, 0.2, 0.1])}, [4]))
    assert sampler.priorities(4).tolist() == pytest.approx([0.5, 3.0, 0.2, 0.1])
    assert sampler.max_priority == 3.0  # max over everything stored, the initial 1.0 included
    buffer.extend(TensorDict({"obs": torch.zeros(2, 2)}, [2]))
    assert sampler.priorities(6).tolist()[4:] == [3.0, 3.0]
    sampler.update_priority(torch.tensor([0]), torch.tensor([7.0]))
    buffer.extend(TensorDict({"obs": torch.zeros(4, 2)}, [4]))  # wraps round: slots 6, 7, 0, 1 are overwritten
    assert sampler.priorities(8).tolist() == pytest.approx([7.0, 7.0, 0.2, 0.1, 3.0, 3.0, 7.0, 7.0])


def test_dqn_loss_priorities_and_weights_round_trip():
    from torchrl.data import OneHot
    from torchrl.modules import QValueActor
    from torchrl.objectives import DQNLoss

    torch.manual_seed(0)
    n, batch = 64, 32
    actor = QValueActor(torch.nn.Linear(3, 4), in_keys=["observation"], spec=OneHot(4))
    loss_fn = DQNLoss(actor, action_space="one_hot", delay_value=False)
    sampler = RankBasedPrioritizedSampler(n, seed=9)
    buffer = TensorDictReplayBuffer(
        storage=LazyTensorStorage(n), sampler=sampler, priority_key="td_error", batch_size=batch
    )
    done = torch.zeros(n, 1, dtype=torch.bool)
    next_td = {"observation": torch.randn(n, 3), "reward": torch.randn(n, 1), "done": done, "terminated": done}
    action = torch.nn.functional.one_hot(torch.randint(0, 4, (n,)), 4)
    buffer.extend(TensorDict({"observation": torch.randn(n, 3), "action": action, "next": next_td}, [n]))

    sample = buffer.sample()
    loss_fn(sample)  # writes sample["td_error"] = delta^2, shape [B, 1]
    buffer.update_tensordict_priority(sample)
    td = sample["td_error"].squeeze(-1)
    assert sampler.priorities(n)[sample["index"]].tolist() == pytest.approx(td.tolist())

    sample = buffer.sample()
    weighted = loss_fn(sample)["loss"]
    sample[PRIORITY_WEIGHT_KEY] = torch.ones(batch)
    assert not torch.allclose(weighted, loss_fn(sample)["loss"])  # DQNLoss reads priority_weight


def test_beta_annealing():
    sampler = ProportionalPrioritizedSampler(N, beta=0.4, seed=10)
    buffer = filled_buffer(sampler, PRIOS)
    scheduler = LinearScheduler(buffer, param_name="beta", final_value=1.0, num_steps=3)
    for _ in range(3):
        scheduler.step()
    assert sampler.beta == pytest.approx(1.0)
    index, info = sampler.sample(buffer.storage, 50)
    expected = ref_weights(ref_proportional(PRIOS, 0.6), 1.0)
    assert info[PRIORITY_WEIGHT_KEY].tolist() == pytest.approx([expected[i] for i in index.tolist()], rel=1e-5)
    sampler.beta = 0.0
    assert torch.equal(sampler.sample(buffer.storage, 5)[1][PRIORITY_WEIGHT_KEY], torch.ones(5))
    with pytest.raises(ValueError, match="beta"):
        sampler.beta = -0.1


# --- errors, reproducibility, persistence ------------------------------------------------------------------------


@pytest.mark.parametrize("cls", [ProportionalPrioritizedSampler, RankBasedPrioritizedSampler])
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -1.0])
def test_bad_priorities_raise(cls, bad):
    sampler = cls(4)
    buffer = filled_buffer(sampler, [1.0, 2.0, 3.0, 4.0], batch_size=None)
    before = sampler.priorities(4).clone()
    with pytest.raises(ValueError, match=cls.__name__):
        sampler.update_priority(torch.tensor([0, 1]), torch.tensor([0.5, bad]))
    sample = buffer.sample(2)
    sample["td_error"] = torch.tensor([bad, 1.0])
    with pytest.raises(ValueError, match="finite and >= 0"):
        buffer.update_tensordict_priority(sample)
    assert torch.equal(sampler.priorities(4), before)


def test_empty_buffer_and_bad_arguments_raise():
    sampler = RankBasedPrioritizedSampler(10)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(10), sampler=sampler, batch_size=4)
    with pytest.raises(RuntimeError, match="empty"):
        buffer.sample()
    with pytest.raises(IndexError, match="out of range"):
        sampler.update_priority(torch.tensor([10]), 1.0)
    with pytest.raises(ValueError, match="alpha"):
        ProportionalPrioritizedSampler(10, alpha=-1.0)
    with pytest.raises(ValueError, match="eps"):
        ProportionalPrioritizedSampler(10, eps=0.0)
    with pytest.raises(ValueError, match="max_capacity"):
        RankBasedPrioritizedSampler(0)


@pytest.mark.parametrize("cls", [ProportionalPrioritizedSampler, RankBasedPrioritizedSampler])
def test_seeded_sampling_is_reproducible_and_independent_of_global_rng(cls):
    def run(seed, disturb):
        sampler = cls(N, seed=seed)
        buffer = filled_buffer(sampler, PRIOS)
        out = []
        for step in range(3):
            if disturb:
                torch.manual_seed(step)
                torch.rand(100)
            out.append(sampler.sample(buffer.storage, 64)[0])
        return torch.stack(out)

    assert torch.equal(run(11, False), run(11, True))
    assert not torch.equal(run(11, False), run(12, False))


def _only_safe_types(value):
    if isinstance(value, dict):
        return all(isinstance(k, str) and _only_safe_types(v) for k, v in value.items())
    if isinstance(value, list):
        return all(_only_safe_types(v) for v in value)
    return isinstance(value, (torch.Tensor, bool, int, float, str))


@pytest.mark.parametrize("cls", [ProportionalPrioritizedSampler, RankBasedPrioritizedSampler])
def test_state_dict_round_trip_weights_only(cls, tmp_path):
    sampler = cls(32, beta=0.4, seed=13)
    buffer = filled_buffer(sampler, PRIOS, capacity=32)
    sampler.sample(buffer.storage, 16)
    sampler.beta = 0.7  # annealed
    state = sampler.state_dict()
    assert _only_safe_types(state)
    assert state["generator_state"].dtype == torch.uint8
    torch.save({"replay_sampler": state}, tmp_path / "ckpt.pt")

    restored = cls(32, seed=999)
    restored.load_state_dict(torch.load(tmp_path / "ckpt.pt", weights_only=True)["replay_sampler"])
    assert restored.beta == 0.7 and restored.size == N and restored.max_priority == sampler.max_priority
    for _ in range(3):
        (i_a, w_a), (i_b, w_b) = sampler.sample(buffer.storage, 16), restored.sample(buffer.storage, 16)
        assert torch.equal(i_a, i_b) and torch.equal(w_a[PRIORITY_WEIGHT_KEY], w_b[PRIORITY_WEIGHT_KEY])

    sampler.dumps(tmp_path / "dump")  # the path ReplayBuffer.dumps takes
    again = cls(32)
    again.loads(tmp_path / "dump")
    assert torch.equal(sampler.sample(buffer.storage, 16)[0], again.sample(buffer.storage, 16)[0])
    twin = copy.deepcopy(sampler)
    assert torch.equal(sampler.sample(buffer.storage, 16)[0], twin.sample(buffer.storage, 16)[0])

    with pytest.raises(ValueError, match="max_capacity"):
        cls(16).load_state_dict(state)
    other = RankBasedPrioritizedSampler if cls is ProportionalPrioritizedSampler else ProportionalPrioritizedSampler
    with pytest.raises(ValueError, match="cannot load"):
        other(32).load_state_dict(state)


def test_buffer_empty_resets_priorities():
    sampler = RankBasedPrioritizedSampler(N)
    buffer = filled_buffer(sampler, PRIOS)
    buffer.empty()
    assert sampler.size == 0 and sampler.max_priority == 1.0
    with pytest.raises(RuntimeError, match="empty"):
        buffer.sample()


def test_sample_time_4000_items():
    """Loose guard against super-linear regressions (the target is well under 2 ms per draw of 132)."""
    n = 4000
    sampler = RankBasedPrioritizedSampler(n, seed=14)
    buffer = filled_buffer(sampler, torch.rand(n).tolist(), batch_size=132)
    times = []
    for _ in range(30):
        sampler.update_priority(torch.randint(0, n, (132,)), torch.rand(132))  # invalidates any cache
        start = time.perf_counter()
        sampler.sample(buffer.storage, 132)
        times.append(time.perf_counter() - start)
    assert statistics.median(times) < 0.02
    assert math.isfinite(sum(times))
