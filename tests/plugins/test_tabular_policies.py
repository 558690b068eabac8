from __future__ import annotations

import numpy as np
import pytest

from manipipe.core.errors import InputError, InvalidInputError
from manipipe.core.spaces import DiscreteSpace
from manipipe.core.types import State, Transition
from manipipe.plugins.learners.tabular import TabularConfig, manipipe_register
from manipipe.plugins.learners.tabular.q_learning import QLearningPolicy
from manipipe.plugins.learners.tabular.sarsa import SarsaPolicy
from manipipe.plugins.learners.tabular.table import QTable, state_key
from manipipe.registry.components import ComponentRegistry

SPACE = DiscreteSpace(2)


def s(i: int) -> State:
    return State(values=np.array([i], dtype=np.int64))


def policy(cls, space=SPACE, **params):
    params.setdefault("alpha", 0.5)
    params.setdefault("gamma", 0.9)
    return cls(params, action_space=space)


def seed_s1(p):
    """Make Q(s1) = [1.0, 3.0] through terminal updates (alpha 0.5)."""
    p.learn(Transition(state=s(1), action=1, reward=6.0, next_state=s(1), terminated=True))
    p.learn(Transition(state=s(1), action=0, reward=2.0, next_state=s(1), terminated=True))
    np.testing.assert_allclose(p.q_values(s(1)), [1.0, 3.0])


# --- update rules ------------------------------------------------------------------------------

def test_q_learning_update_by_hand():
    p = policy(QLearningPolicy)
    first = p.learn(Transition(state=s(1), action=1, reward=6.0, next_state=s(1), terminated=True))
    assert first["td_error"] == pytest.approx(6.0)
    p.learn(Transition(state=s(1), action=0, reward=2.0, next_state=s(1), terminated=True))
    np.testing.assert_allclose(p.q_values(s(1)), [1.0, 3.0])
    metrics = p.learn(Transition(state=s(0), action=0, reward=1.0, next_state=s(1)))
    # target = 1 + 0.9 * max(1, 3) = 3.7; Q = 0 + 0.5 * 3.7
    assert metrics["td_error"] == pytest.approx(3.7)
    np.testing.assert_allclose(p.q_values(s(0)), [1.85, 0.0])
    # a second update moves halfway again: 1.85 + 0.5 * (3.7 - 1.85)
    p.learn(Transition(state=s(0), action=0, reward=1.0, next_state=s(1)))
    assert p.q_values(s(0))[0] == pytest.approx(2.775)


def test_sarsa_uses_next_action_not_the_max():
    p = policy(SarsaPolicy)
    seed_s1(p)
    metrics = p.learn(Transition(state=s(0), action=0, reward=1.0, next_state=s(1), next_action=0))
    # target = 1 + 0.9 * Q(s1, 0) = 1.9, not 1 + 0.9 * 3
    assert metrics["td_error"] == pytest.approx(1.9)
    np.testing.assert_allclose(p.q_values(s(0)), [0.95, 0.0])
    p.learn(Transition(state=s(0), action=1, reward=1.0, next_state=s(1), next_action=1))
    np.testing.assert_allclose(p.q_values(s(0)), [0.95, 0.5 * (1 + 0.9 * 3.0)])


@pytest.mark.parametrize("cls", [QLearningPolicy, SarsaPolicy])
def test_terminal_transition_does_not_bootstrap(cls):
    p = policy(cls)
    seed_s1(p)
    p.learn(Transition(state=s(0), action=1, reward=2.0, next_state=s(1), terminated=True, next_action=1))
    assert p.q_values(s(0))[1] == pytest.approx(1.0)


def test_truncated_transition_still_bootstraps():
    p = policy(QLearningPolicy)
    seed_s1(p)
    p.learn(Transition(state=s(0), action=0, reward=1.0, next_state=s(1), truncated=True))
    assert p.q_values(s(0))[0] == pytest.approx(1.85)
    q = policy(SarsaPolicy)
    seed_s1(q)
    q.learn(Transition(state=s(0), action=0, reward=1.0, next_state=s(1), truncated=True, next_action=1))
    assert q.q_values(s(0))[0] == pytest.approx(1.85)


def test_sarsa_needs_the_next_action():
    p = policy(SarsaPolicy)
    with pytest.raises(InvalidInputError, match="SARSA needs the next action"):
        p.learn(Transition(state=s(0), action=0, reward=1.0, next_state=s(1)))
    with pytest.raises(InvalidInputError, match="SARSA needs the next action"):
        p.learn(Transition(state=s(0), action=0, reward=1.0, next_state=s(1), truncated=True))
    with pytest.raises(InvalidInputError, match="next_action"):
        p.learn(Transition(state=s(0), action=0, reward=1.0, next_state=s(1), next_action=7))
    assert p.step == 0 and len(p.table) == 0
    p.learn(Transition(state=s(0), action=0, reward=1.0, next_state=s(1), terminated=True))
    assert p.q_values(s(0))[0] == pytest.approx(0.5)


@pytest.mark.parametrize("cls", [QLearningPolicy, SarsaPolicy])
def test_bad_transitions_are_refused(cls):
    p = policy(cls)
    with pytest.raises(InvalidInputError):
        p.learn(Transition(state=s(0), action=2, reward=1.0, next_state=s(1), terminated=True))
    with pytest.raises(InvalidInputError, match="finite"):
        p.learn(Transition(state=s(0), action=0, reward=float("nan"), next_state=s(1), terminated=True))


def test_initial_q_is_used_for_unseen_states():
    p = policy(QLearningPolicy, initial_q=2.0)
    np.testing.assert_allclose(p.q_values(s(5)), [2.0, 2.0])
    p.learn(Transition(state=s(0), action=0, reward=0.0, next_state=s(9)))
    # target = 0 + 0.9 * 2 = 1.8; Q = 2 + 0.5 * (1.8 - 2)
    np.testing.assert_allclose(p.q_values(s(0)), [1.9, 2.0])
    assert s(9) is not None and len(p.table) == 1  # reading s' does not insert it


# --- exploration -------------------------------------------------------------------------------

def test_epsilon_schedule_advances_once_per_learn():
    p = policy(QLearningPolicy, epsilon={"start": 1.0, "end": 0.0, "steps": 4})
    assert p.step == 0 and p.epsilon == 1.0
    seen = []
    for _ in range(5):
        seen.append(p.learn(Transition(state=s(0), action=0, reward=0.0, next_state=s(1)))["epsilon"])
    assert seen == [0.75, 0.5, 0.25, 0.0, 0.0]
    assert p.step == 5
    p.act(s(0), rng=np.random.default_rng(0))
    assert p.step == 5  # acting does not advance the schedule


def test_greedy_picks_the_argmax_and_breaks_ties_uniformly():
    space = DiscreteSpace(4)
    p = policy(QLearningPolicy, space=space, epsilon={"start": 1.0, "end": 1.0})
    for action, reward in ((0, 1.0), (2, 5.0), (3, 5.0)):
        p.learn(Transition(state=s(0), action=action, reward=reward, next_state=s(0), terminated=True))
    picks = {p.act(s(0), rng=np.random.default_rng(seed), explore=False) for seed in range(40)}
    assert picks == {2, 3}
    p.learn(Transition(state=s(0), action=3, reward=5.0, next_state=s(0), terminated=True))
    assert all(p.act(s(0), rng=np.random.default_rng(seed), explore=False) == 3 for seed in range(20))


def test_exploration_covers_all_actions_and_can_be_masked():
    space = DiscreteSpace(5)
    p = policy(QLearningPolicy, space=space, epsilon={"start": 1.0, "end": 1.0})
    rng = np.random.default_rng(1)
    assert {p.act(s(0), rng=rng) for _ in range(200)} == set(range(5))
    masked = policy(QLearningPolicy, space=space, epsilon={"start": 1.0, "end": 1.0}, explore_valid_only=True)
    valid = np.array([False, True, False, True, False])
    state = State(values=np.array([0]), valid_actions=valid)
    assert {masked.act(state, rng=rng) for _ in range(200)} == {1, 3}
    # greedy ties are broken among the valid actions too
    assert {masked.act(state, rng=rng, explore=False) for _ in range(50)} == {1, 3}
    # an all-False mask is ignored rather than leaving nothing to choose
    empty = State(values=np.array([0]), valid_actions=np.zeros(5, dtype=bool))
    assert {masked.act(empty, rng=rng) for _ in range(200)} == set(range(5))
    # without explore_valid_only the mask is not used
    assert {p.act(state, rng=rng) for _ in range(200)} == set(range(5))
    with pytest.raises(InvalidInputError, match="valid_actions"):
        masked.act(State(values=np.array([0]), valid_actions=np.ones(3, dtype=bool)), rng=rng)


def test_seeded_determinism():
    def run(seed: int) -> list[int]:
        p = policy(QLearningPolicy, space=DiscreteSpace(3), epsilon={"start": 0.5, "end": 0.5})
        rng = np.random.default_rng(seed)
        actions = []
        for t in range(60):
            a = p.act(s(t % 4), rng=rng)
            actions.append(a)
            p.learn(Transition(state=s(t % 4), action=a, reward=float(a == 2), next_state=s((t + 1) % 4)))
        return actions

    assert run(7) == run(7)
    assert run(7) != run(8)


# --- checkpoints -------------------------------------------------------------------------------

def trained(cls, space=SPACE):
    p = policy(cls, space=space)
    rng = np.random.default_rng(3)
    for t in range(40):
        a = p.act(s(t % 3), rng=rng)
        p.learn(Transition(state=s(t % 3), action=a, reward=float(t % 5), next_state=s((t + 1) % 3),
                           next_action=int(rng.integers(space.n))))
    return p


@pytest.mark.parametrize("cls", [QLearningPolicy, SarsaPolicy])
@pytest.mark.parametrize("name", ["policy.npz", "policy.ckpt"])
def test_save_load_round_trip(tmp_path, cls, name):
    p = trained(cls)
    path = p.save(tmp_path / name)
    assert path == tmp_path / name and path.is_file()
    assert sorted(f.name for f in tmp_path.iterdir()) == [name]
    q = policy(cls)
    q.load(path)
    assert q.step == p.step
    for i in range(4):
        np.testing.assert_array_equal(q.q_values(s(i)), p.q_values(s(i)))
        for seed in range(5):
            for explore in (True, False):
                assert q.act(s(i), rng=np.random.default_rng(seed), explore=explore) == p.act(
                    s(i), rng=np.random.default_rng(seed), explore=explore
                )


def test_state_dict_is_arrays_and_ints_and_is_copied():
    p = trained(QLearningPolicy)
    state = p.state_dict()
    assert state["keys"].dtype == np.uint8 and state["keys"].ndim == 1
    assert state["offsets"].dtype == np.int64 and len(state["offsets"]) == len(p.table) + 1
    assert state["values"].dtype == np.float64 and state["values"].shape == (len(p.table), 2)
    assert isinstance(state["step"], int) and state["step"] == 40
    q = policy(QLearningPolicy)
    q.load_state_dict(state)
    state["values"][:] = 99.0
    np.testing.assert_array_equal(q.q_values(s(0)), p.q_values(s(0)))
    assert not np.any(p.q_values(s(0)) == 99.0)
    with pytest.raises(InvalidInputError, match="actions"):
        policy(QLearningPolicy, space=DiscreteSpace(3)).load_state_dict(p.state_dict())


def test_loading_a_corrupt_file_raises(tmp_path):
    bad = tmp_path / "corrupt.npz"
    bad.write_bytes(np.random.default_rng(0).bytes(500))
    with pytest.raises(InvalidInputError, match=r"corrupt\.npz.*not a numpy \.npz archive"):
        policy(QLearningPolicy).load(bad)
    good = trained(QLearningPolicy).save(tmp_path / "good.npz")
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(InvalidInputError, match=r"truncated\.npz"):
        policy(QLearningPolicy).load(truncated)
    with pytest.raises(InvalidInputError, match="no such checkpoint"):
        policy(QLearningPolicy).load(tmp_path / "missing.npz")


def test_loading_a_foreign_npz_raises(tmp_path):
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, weights=np.arange(4.0))
    with pytest.raises(InvalidInputError, match=r"foreign\.npz.*missing entries") as info:
        policy(QLearningPolicy).load(foreign)
    assert str(info.value).count("foreign.npz") == 1
    npy = tmp_path / "array.npy"
    np.save(npy, np.arange(3))
    with pytest.raises(InvalidInputError, match=r"not an \.npz"):
        policy(QLearningPolicy).load(npy)


def test_loading_a_mismatched_file_raises(tmp_path):
    path = trained(QLearningPolicy).save(tmp_path / "two_actions.npz")
    with pytest.raises(InvalidInputError, match=r"two_actions\.npz.*2 actions.*3"):
        policy(QLearningPolicy, space=DiscreteSpace(3)).load(path)
    with pytest.raises(InvalidInputError, match="algorithm 'q_learning'"):
        policy(SarsaPolicy).load(path)


def test_loading_a_tampered_file_raises(tmp_path):
    path = trained(QLearningPolicy).save(tmp_path / "ok.npz")
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["values"] = arrays["values"][:-1]
    tampered = tmp_path / "tampered.npz"
    np.savez(tampered, **arrays)
    with pytest.raises(InvalidInputError, match=r"tampered\.npz"):
        policy(QLearningPolicy).load(tampered)


# --- state keys --------------------------------------------------------------------------------

def test_state_keys():
    grid = np.arange(160, dtype=np.uint8).reshape(10, 16) % 4
    assert state_key(grid) == state_key(grid.copy())
    assert state_key(grid[:, ::-1]) == state_key(np.ascontiguousarray(grid[:, ::-1]))
    assert state_key(grid) != state_key(grid.astype(np.int64))
    assert state_key(grid) != state_key(grid.reshape(16, 10))
    assert state_key(grid) != state_key(grid.reshape(-1))
    assert state_key(np.array(3)) == state_key(np.int64(3)) != state_key(np.array([3]))
    assert state_key(np.array([0.0, 1.0])) == state_key(np.array([-0.0, 1.0]))
    big = np.arange(6, dtype=">i4")
    assert state_key(big) == state_key(np.arange(6, dtype="<i4"))
    assert isinstance(state_key(grid), bytes)
    with pytest.raises(InvalidInputError):
        state_key(np.array([object()]))


def test_qtable_reads_do_not_insert():
    table = QTable(3, initial=0.5)
    key = state_key(np.array([1]))
    np.testing.assert_array_equal(table.values(key), [0.5, 0.5, 0.5])
    assert table.max_value(key) == 0.5 and len(table) == 0
    table.row(key)[1] = 2.0
    assert len(table) == 1 and table.greedy(key, np.random.default_rng(0)) == 1


# --- learning and registration -----------------------------------------------------------------

def test_q_learning_learns_a_toy_chain():
    """A 5-state corridor: action 1 moves right (reward 1 at the end, terminal), action 0 moves left."""
    p = policy(QLearningPolicy, alpha=0.5, gamma=0.9, epsilon={"start": 1.0, "end": 0.1, "steps": 200})
    rng = np.random.default_rng(0)
    updates = 0
    while updates < 400:
        pos = 0
        for _ in range(20):
            a = p.act(s(pos), rng=rng)
            nxt = min(pos + 1, 4) if a == 1 else max(pos - 1, 0)
            done = nxt == 4
            p.learn(Transition(state=s(pos), action=a, reward=1.0 if done else 0.0, next_state=s(nxt),
                               terminated=done))
            updates += 1
            pos = nxt
            if done:
                break
    for pos in range(4):
        assert p.act(s(pos), rng=rng, explore=False) == 1
    assert p.q_values(s(3))[1] == pytest.approx(1.0, abs=0.05)
    assert p.q_values(s(2))[1] == pytest.approx(0.9, abs=0.1)


def test_registration_and_config():
    registry = ComponentRegistry()
    manipipe_register(registry)
    assert registry.names("policy") == ["q_learning", "sarsa"]
    built = registry.build("policy", "sarsa", {"alpha": 0.25}, action_space=DiscreteSpace.grid(10, 16))
    assert isinstance(built, SarsaPolicy) and built.registry_name == "sarsa" and built.learns
    assert built.settings.alpha == 0.25 and built.settings.epsilon.start == 0.7
    assert isinstance(registry.build("policy", "q_learning", action_space=SPACE), QLearningPolicy)
    assert TabularConfig().gamma == 0.9
    for bad in ({"alpha": 0.0}, {"gamma": 1.5}, {"epsilon": {"start": 2}}, {"beta": 1}):
        with pytest.raises(InputError):
            QLearningPolicy(bad, action_space=SPACE)


def test_grid_states_work():
    space = DiscreteSpace.grid(10, 16)
    p = policy(QLearningPolicy, space=space, epsilon={"start": 0.0, "end": 0.0})
    grid = np.zeros((10, 16), dtype=np.uint8)
    grid[4, 5] = 2
    state = State(values=grid)
    p.learn(Transition(state=state, action=4 * 16 + 5, reward=10.0, next_state=state, terminated=True))
    assert p.act(state, rng=np.random.default_rng(0)) == 4 * 16 + 5
    assert grid[4, 5] == 2 and grid.sum() == 2
