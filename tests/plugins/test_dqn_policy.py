"""The ``dqn`` policy on real TorchRL components at small sizes (8-channel networks, batches of 8-16)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchrl.data import TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import PrioritizedSampler
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss

from manipipe.core.errors import InvalidInputError
from manipipe.core.spaces import DiscreteSpace
from manipipe.core.types import State, Transition
from manipipe.plugins.learners.dqn.config import DQNConfig
from manipipe.plugins.learners.dqn.policy import DQNPolicy

SPACE = DiscreteSpace.grid(10, 16)
SMALL = {"channels": 8, "batch_size": 8, "learn_starts": 4, "buffer_size": 256}


def grid_state(cells: list[tuple[int, int]], target: list[tuple[int, int]] = ()) -> State:
    """A state with the rope (value 2) in ``cells`` and the target (value 1) in ``target``; overlaps are 3."""
    values = np.zeros((10, 16), dtype=np.int64)
    for i, j in target:
        values[i, j] += 1
    for i, j in cells:
        values[i, j] += 2
    return State(values=values, valid_actions=(values >= 2).reshape(-1))


def policy(**params: object) -> DQNPolicy:
    return DQNPolicy({**SMALL, **params}, action_space=SPACE)


def transitions(count: int, seed: int = 0) -> list[Transition]:
    rng = np.random.default_rng(seed)
    out = []
    for t in range(count):
        cells = [(int(rng.integers(10)), int(rng.integers(16))) for _ in range(6)]
        nxt = [(int(rng.integers(10)), int(rng.integers(16))) for _ in range(6)]
        s, s2 = grid_state(cells, cells[:2]), grid_state(nxt, cells[:2])
        out.append(Transition(state=s, action=int(np.flatnonzero(s.valid_actions)[0]), reward=float(rng.uniform(0, 10)),
                              next_state=s2, terminated=t % 5 == 4))
    return out


def test_built_from_torchrl_parts_with_the_papers_defaults():
    p = DQNPolicy({}, action_space=SPACE)
    assert isinstance(p.actor, QValueActor)
    assert isinstance(p.loss_module, DQNLoss) and p.loss_module.double_dqn
    assert isinstance(p.buffer, TensorDictReplayBuffer)
    assert isinstance(p.buffer.sampler, PrioritizedSampler)
    assert type(p.buffer.sampler).__name__ == "RankBasedPrioritizedSampler"
    assert isinstance(p.optimizer, torch.optim.Adam) and p.optimizer.param_groups[0]["lr"] == 1e-4
    assert p.loss_module.value_estimator.gamma == pytest.approx(0.5)
    assert p.buffer._batch_size == 132
    assert p.epsilon == pytest.approx(0.7) and p.settings.epsilon.value(10_000) == pytest.approx(0.1)


def test_network_has_five_convolutions_with_batch_norm_and_keeps_the_grid_size():
    p = DQNPolicy({}, action_space=SPACE)
    modules = list(p.network.modules())
    assert sum(isinstance(m, torch.nn.Conv2d) for m in modules) == 5
    assert sum(isinstance(m, torch.nn.BatchNorm2d) for m in modules) == 4
    assert sum(isinstance(m, torch.nn.ReLU) for m in modules) == 4
    out = p.network(torch.zeros(3, 10, 16, dtype=torch.uint8))
    assert out.shape == (3, 160)
    assert p.action_values(grid_state([(1, 1)])).shape == (10, 16)
    first = next(m for m in modules if isinstance(m, torch.nn.Conv2d))
    assert first.in_channels == 4
    raw = policy(encoding="raw", batch_norm=False)
    raw_first = next(m for m in raw.network.modules() if isinstance(m, torch.nn.Conv2d))
    assert raw_first.in_channels == 1
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in raw.network.modules())


def test_greedy_action_is_the_argmax_of_the_q_map_over_valid_cells():
    state = grid_state([(2, 3), (2, 4), (5, 9), (7, 1)])
    rng = np.random.default_rng(0)
    masked = policy()
    q = masked.action_values(state).reshape(-1)
    valid = np.flatnonzero(state.valid_actions)
    assert masked.act(state, rng=rng, explore=False) == int(valid[np.argmax(q[valid])])
    unmasked = policy(valid_actions_only=False)
    assert unmasked.act(state, rng=rng, explore=False) == int(np.argmax(unmasked.action_values(state)))


def test_exploration_stays_on_valid_cells_and_uses_only_the_given_rng():
    state = grid_state([(2, 3), (2, 4), (5, 9)])
    p = policy(epsilon={"start": 1.0, "end": 1.0, "steps": 1})
    actions = {p.act(state, rng=np.random.default_rng(k), explore=True) for k in range(40)}
    assert actions == set(np.flatnonzero(state.valid_actions).tolist())
    a = [p.act(state, rng=np.random.default_rng(5)) for _ in range(5)]
    torch.manual_seed(123)
    b = [p.act(state, rng=np.random.default_rng(5)) for _ in range(5)]
    assert a == b


def train_on_one_paying_cell(p: DQNPolicy, state: State, cells: list[tuple[int, int]], paying: tuple[int, int], *,
                             rng: np.random.Generator, transitions: int) -> None:
    """Terminal grasps of random ``cells`` in ``state``: reward 10 for ``paying``, 0 for the others, 2 updates each."""
    for _ in range(transitions):
        i, j = cells[int(rng.integers(len(cells)))]
        p.learn(Transition(state=state, action=i * 16 + j, reward=10.0 if (i, j) == paying else 0.0,
                           next_state=state, terminated=True), updates=2)


def test_learns_which_cell_pays():
    """Reward 10 for grasping cell (4, 7), 0 elsewhere (terminal): after training the greedy action is (4, 7)."""
    cells = [(4, 5), (4, 6), (4, 7), (4, 8), (4, 9)]
    state = grid_state(cells, target=[(6, 6)])
    p = policy(learning_rate=3e-3, batch_size=16, target_update="hard", hard_update_every=10)
    rng = np.random.default_rng(1)
    train_on_one_paying_cell(p, state, cells, (4, 7), rng=rng, transitions=60)
    assert p.act(state, rng=rng, explore=False) == 4 * 16 + 7
    q = p.action_values(state)
    assert q[4, 7] == pytest.approx(10.0, abs=2.5)
    assert max(q[i, j] for i, j in cells if (i, j) != (4, 7)) < 3.0


def test_mirror_augmentation_stores_the_three_mirror_images_of_each_transition():
    state = grid_state([(1, 2), (1, 3), (2, 3)], target=[(1, 2), (7, 9)])
    nxt = grid_state([(1, 2), (6, 9), (7, 9)], target=[(1, 2), (7, 9)])
    p = policy(augment="mirror")
    p.learn(Transition(state=state, action=1 * 16 + 3, reward=5.0, next_state=nxt, terminated=False), updates=0)
    assert len(p.buffer) == 4 and p.step == 1  # one learn call: the schedules advance once
    items = p.buffer.storage.get(list(range(4)))
    grid, after = torch.as_tensor(state.values), torch.as_tensor(nxt.values)
    for item, dims, cell in zip(items[1:], [(1,), (0,), (0, 1)], [(1, 12), (8, 3), (8, 12)], strict=True):
        assert torch.equal(item["observation"].long(), grid.flip(dims))
        assert torch.equal(item["next", "observation"].long(), after.flip(dims))
        assert int(item["action"]) == cell[0] * 16 + cell[1]
        assert bool(item["valid_mask"].reshape(10, 16)[cell])  # the mirrored grasp is still on the rope
        assert torch.equal(item["next", "action_mask"].reshape(10, 16), (after.flip(dims) >= 2))
        assert float(item["next", "reward"]) == 5.0
    plain = policy()
    plain.learn(Transition(state=state, action=1 * 16 + 3, reward=5.0, next_state=nxt, terminated=False), updates=0)
    assert len(plain.buffer) == 1


def test_mirror_augmentation_generalises_a_learned_cell_to_its_mirror_image():
    """Trained only on one side of the table, the mirrored replay makes the mirrored grasp the greedy one."""
    cells = [(4, 2), (4, 3), (4, 4), (4, 5)]
    state = grid_state(cells, target=[(6, 3)])
    mirror = grid_state([(4, 15 - j) for _, j in cells], target=[(6, 12)])
    p = policy(augment="mirror", learning_rate=3e-3, batch_size=16, target_update="hard", hard_update_every=10)
    rng = np.random.default_rng(2)
    train_on_one_paying_cell(p, state, cells, (4, 4), rng=rng, transitions=50)
    assert p.act(state, rng=rng, explore=False) == 4 * 16 + 4
    assert p.act(mirror, rng=rng, explore=False) == 4 * 16 + 11


def test_large_margin_loss_imitates_the_demonstrator():
    """With equal rewards everywhere TD alone has no preference; DQfD's margin makes the demonstrated cell win."""
    cells = [(4, 5), (4, 6), (4, 7), (4, 8)]
    state = grid_state(cells)
    rng = np.random.default_rng(2)

    def trained(margin: float) -> DQNPolicy:
        p = policy(learning_rate=3e-3, batch_size=16, demonstration_margin=margin, seed=4)
        for _ in range(40):
            p.learn(Transition(state=state, action=4 * 16 + 8, reward=5.0, next_state=state, terminated=True,
                               info={"phase": "demonstration"}), updates=2)
        return p

    imitator = trained(0.8)
    q = imitator.action_values(state)
    assert imitator.act(state, rng=rng, explore=False) == 4 * 16 + 8
    assert q[4, 8] - max(q[i, j] for i, j in cells[:3]) >= 0.4


def test_td_target_bootstraps_from_the_best_valid_next_cell():
    p = policy(double_dqn=False)
    s = grid_state([(1, 1), (1, 2)])
    s2 = grid_state([(8, 14), (8, 15)])
    for _ in range(4):
        p.learn(Transition(state=s, action=1 * 16 + 1, reward=3.0, next_state=s2), updates=0)
    batch = p.buffer.sample()
    p.network.eval()
    p.loss_module(batch)
    with torch.no_grad():
        q_sa = p.network(batch["observation"][:1])[0, 17]
        q_next = p.network(batch["next", "observation"][:1])[0]
    valid = torch.as_tensor(s2.valid_actions)
    expected = (q_sa - (3.0 + 0.5 * q_next[valid].max())) ** 2
    assert float(batch["td_error"][0]) == pytest.approx(float(expected), rel=1e-4)
    assert float(q_next.max()) != pytest.approx(float(q_next[valid].max()))  # the mask matters here


def _target_and_online(p: DQNPolicy) -> tuple[torch.Tensor, torch.Tensor]:
    target = torch.cat([v.flatten() for v in p.loss_module.target_value_network_params.values(True, True)
                        if v.is_floating_point()])
    online = torch.cat([v.flatten() for v in p.loss_module.value_network_params.values(True, True)
                        if v.is_floating_point()])
    return target.detach().clone(), online.detach().clone()


def test_hard_target_update_copies_every_n_updates():
    p = policy(target_update="hard", hard_update_every=3, learning_rate=1e-2, batch_norm=False)
    for t in transitions(4):
        p.learn(t, updates=0)
    p.update()
    p.update()
    target, online = _target_and_online(p)
    assert not torch.allclose(target, online)
    p.update()
    target, online = _target_and_online(p)
    assert torch.allclose(target, online)


def test_soft_target_update_moves_by_tau():
    p = policy(target_update="soft", tau=0.25, learning_rate=1e-2, batch_norm=False)
    for t in transitions(4):
        p.learn(t, updates=0)
    before, _ = _target_and_online(p)
    p.update()
    after, online = _target_and_online(p)
    torch.testing.assert_close(after, 0.75 * before + 0.25 * online, rtol=1e-5, atol=1e-6)


def test_updates_per_transition_and_learn_starts():
    p = policy(learn_starts=3)
    ts = transitions(5)
    assert "loss" not in p.learn(ts[0], updates=4)
    p.learn(ts[1], updates=4)
    metrics = p.learn(ts[2], updates=4)
    assert p.updates == 4 and {"loss", "td_error", "epsilon", "beta"} <= set(metrics)
    p.learn(ts[3], updates=0)
    assert p.updates == 4 and p.step == 4
    with pytest.raises(InvalidInputError, match="updates"):
        p.learn(ts[4], updates=-1)


def test_reseed_gives_the_same_weights_for_the_same_seed_only():
    a, b, c = policy(), policy(), policy()
    a.reseed(11)
    b.reseed(11)
    c.reseed(12)
    state = grid_state([(3, 3), (3, 4)])
    np.testing.assert_array_equal(a.action_values(state), b.action_values(state))
    assert not np.array_equal(a.action_values(state), c.action_values(state))


def test_training_split_by_a_checkpoint_equals_training_straight_through(tmp_path):
    ts = transitions(24, seed=3)
    straight = policy()
    for t in ts:
        straight.learn(t, updates=2)
    first = policy()
    for t in ts[:12]:
        first.learn(t, updates=2)
    path = first.save(tmp_path / "dqn.ckpt")
    payload = torch.load(path, weights_only=True)  # plain tensors and values only
    assert payload["format"] == "manipipe.dqn"
    resumed = policy()
    resumed.load(path)
    for t in ts[12:]:
        resumed.learn(t, updates=2)
    a, b = straight.state_dict(), resumed.state_dict()
    for key, value in a["loss_module"].items():
        torch.testing.assert_close(b["loss_module"][key], value, rtol=0, atol=0)
    assert a["replay"]["sampler"].keys() == b["replay"]["sampler"].keys()
    assert (a["step"], a["updates"]) == (b["step"], b["updates"])


def test_corrupt_foreign_and_mismatched_checkpoints_are_clear_errors(tmp_path):
    corrupt = tmp_path / "corrupt.ckpt"
    corrupt.write_bytes(b"\x00garbage" * 20)
    with pytest.raises(InvalidInputError, match="not a dqn checkpoint"):
        policy().load(corrupt)
    foreign = tmp_path / "foreign.ckpt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(InvalidInputError, match="not a dqn checkpoint"):
        policy().load(foreign)
    pickled = tmp_path / "pickled.ckpt"
    torch.save({"format": "manipipe.dqn", "obj": np.random.default_rng(0)}, pickled)  # needs unsafe globals
    with pytest.raises(InvalidInputError, match="not a dqn checkpoint"):
        policy().load(pickled)
    small = policy()
    for t in transitions(6):
        small.learn(t)
    path = small.save(tmp_path / "small.ckpt")
    with pytest.raises(InvalidInputError, match="does not match"):
        policy(channels=16).load(path)


def test_device_choices():
    assert policy(device="auto").device.type == ("cuda" if torch.cuda.is_available() else "cpu")
    if torch.cuda.is_available():
        assert next(policy(device="cuda").network.parameters()).is_cuda
    else:
        with pytest.raises(InvalidInputError, match="cuda"):
            policy(device="cuda")


def test_config_rejects_an_even_kernel_and_a_non_grid_space():
    with pytest.raises(ValueError, match="odd"):
        DQNConfig(kernel_size=4)
    with pytest.raises(InvalidInputError, match="grid action space"):
        DQNPolicy(SMALL, action_space=DiscreteSpace(7))


def test_spec_error_for_a_bad_dqn_param_names_file_line_and_choices(tmp_path, cli, problem_line, repo):
    import re

    text = (repo / "examples" / "dlo_reshape_dqn.yaml").read_text().replace("replay: rank", "replay: ranked")
    spec = tmp_path / "bad.yaml"
    spec.write_text(text)
    code, _, err = cli("validate", str(spec))
    assert code == 2
    line = err.strip()
    assert re.match(problem_line, line), line
    assert "policy.params.replay" in line and "'rank'" in line and "'proportional'" in line
    assert "Traceback" not in err


def featured_state(cells: list[tuple[int, int]], offsets: dict[tuple[int, int], tuple[float, float]]) -> State:
    """A rope state whose release_drow / release_dcol planes hold ``offsets`` (0 elsewhere)."""
    base = grid_state(cells)
    drow, dcol = np.zeros((10, 16)), np.zeros((10, 16))
    for (i, j), (dr, dc) in offsets.items():
        drow[i, j], dcol[i, j] = dr, dc
    return State(values=base.values, valid_actions=base.valid_actions,
                 features={"release_drow": drow, "release_dcol": dcol})


def test_avoid_repeats_never_chooses_the_same_cell_twice_in_an_unchanged_state():
    state = grid_state([(2, 3), (2, 4), (5, 9)])
    rng = np.random.default_rng(0)
    plain = policy()
    assert len({plain.act(state, rng=rng, explore=False) for _ in range(3)}) == 1  # the paper's greedy policy loops
    avoiding = policy(avoid_repeats=True)
    chosen = [avoiding.act(state, rng=rng, explore=False) for _ in range(3)]
    assert sorted(chosen) == sorted(np.flatnonzero(state.valid_actions).tolist())  # each rope cell once
    assert avoiding.act(state, rng=rng, explore=False) in chosen  # all tried: it may choose among them again
    moved = grid_state([(2, 3), (2, 4), (6, 9)])
    first = avoiding.act(moved, rng=rng, explore=False)
    assert first == plain.act(moved, rng=rng, explore=False)  # a changed state starts afresh


def test_avoid_repeats_memory_survives_a_checkpoint():
    state = grid_state([(2, 3), (2, 4), (5, 9)])
    rng = np.random.default_rng(0)
    first = policy(avoid_repeats=True)
    tried = first.act(state, rng=rng, explore=False)
    second = policy(avoid_repeats=True)
    second.load_state_dict(first.state_dict())
    assert second.act(state, rng=rng, explore=False) != tried


def test_input_features_reach_the_network_and_change_its_values():
    cells = [(2, 3), (2, 4), (5, 9)]
    p = policy(input_features=["release_drow", "release_dcol"])
    assert p.network.body[0].in_channels == 4 + 2
    still = p.action_values(featured_state(cells, {}))
    moved = p.action_values(featured_state(cells, {(5, 9): (0.5, -0.5)}))
    assert not np.allclose(still, moved)
    for t in transitions(12):
        p.learn(Transition(state=featured_state(cells, {(2, 3): (0.1, 0.2)}), action=t.action, reward=t.reward,
                           next_state=featured_state(cells, {}), terminated=t.terminated), updates=1)
    assert p.updates > 0


def test_a_missing_feature_plane_is_one_line_naming_what_the_state_has():
    p = policy(input_features=["release_drow", "curvature"])
    with pytest.raises(InvalidInputError, match=r"\['curvature'\] are not in the state's features .*release_dcol"):
        p.act(featured_state([(1, 1)], {}), rng=np.random.default_rng(0), explore=False)


def test_a_feature_skip_adds_the_weighted_planes_to_the_q_values_and_learns_its_weight():
    cells = [(2, 3), (2, 4), (5, 9)]
    plain = policy(input_features=["release_drow", "release_dcol"], batch_norm=False)
    skip = policy(input_features=["release_drow", "release_dcol"], batch_norm=False, feature_skip=10.0)
    skip.network.body.load_state_dict(plain.network.body.state_dict())  # the same body: only the skip differs
    state = featured_state(cells, {(5, 9): (0.5, -0.2)})
    difference = (skip.action_values(state) - plain.action_values(state)).reshape(10, 16)
    expected = np.zeros((10, 16))
    expected[5, 9] = 10.0 * (0.5 - 0.2)
    np.testing.assert_allclose(difference, expected, atol=1e-5)
    before = skip.network.skip.weight.detach().clone()
    for t in transitions(12):
        skip.learn(Transition(state=state, action=5 * 16 + 9, reward=t.reward, next_state=featured_state(cells, {}),
                              terminated=True), updates=1)
    assert not torch.equal(skip.network.skip.weight.detach(), before)


def test_dilated_convolutions_and_coordinates_widen_what_a_cell_sees():
    def reach(**params: object) -> int:
        """How many columns away an input change at column 0 moves the outputs."""
        p = policy(batch_norm=False, **params)
        a, b = grid_state([(5, 0)]), grid_state([(5, 0), (5, 1)])
        changed = np.abs(p.action_values(a) - p.action_values(b)).max(axis=0) > 0
        return int(np.flatnonzero(changed).max())

    assert reach() <= 6  # five 3x3 layers: 5 cells either way of column 0-1
    assert reach(dilations=[1, 2, 4, 8, 1]) == 15  # the whole 16-wide grid
    p = policy(coord_channels=True)
    assert p.network.body[0].in_channels == 4 + 2
    empty = State(values=np.zeros((10, 16), dtype=np.int64), valid_actions=np.ones(160, dtype=bool))
    assert np.ptp(p.action_values(empty)) > 0  # the same input everywhere, told apart by position


@pytest.mark.parametrize(("params", "message"), [
    ({"dilations": [1, 2]}, "one entry per convolution"),
    ({"dilations": [1, 2, 0, 1, 1]}, "between 1 and 16"),
    ({"input_features": ["a", "a"]}, "names a plane twice"),
    ({"input_features": ["release_drow"], "augment": "mirror"}, "cannot be used with input_features"),
    ({"feature_skip": 1.0}, "name them in input_features"),
])
def test_bad_network_params_are_refused(params, message):
    with pytest.raises(ValueError, match=message):
        DQNConfig.model_validate(params)
