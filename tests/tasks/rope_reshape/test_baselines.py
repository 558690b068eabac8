from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from manipipe.core.camera import CameraModel
from manipipe.core.errors import InvalidInputError
from manipipe.core.spaces import DiscreteSpace
from manipipe.core.types import GroundTruth, State
from manipipe.plugins.learners.heuristic import manipipe_register as register_heuristic
from manipipe.plugins.learners.heuristic.random_policy import RandomPolicy
from manipipe.plugins.tasks.rope_reshape import manipipe_register as register_rope
from manipipe.plugins.tasks.rope_reshape.baselines.oracle import OraclePolicy
from manipipe.plugins.tasks.rope_reshape.baselines.path_order import PathOrderPolicy
from manipipe.plugins.tasks.rope_reshape.baselines.random_free_point import RandomFreePointPolicy
from manipipe.plugins.tasks.rope_reshape.dlo.grid import spatial_grid
from manipipe.plugins.tasks.rope_reshape.dlo.raster import rasterize_path
from manipipe.plugins.tasks.rope_reshape.dlo.state import combine_state
from manipipe.plugins.tasks.rope_reshape.state import RopeState
from manipipe.registry.components import ComponentRegistry

ROWS, COLS = 10, 16
WIDTH, HEIGHT = 640, 400  # 40 x 40 pixel cells
SPACE = DiscreteSpace.grid(ROWS, COLS)
# Overhead camera 1 m above (0.4, 0.25): world +x to the right of the image, +y to its top.
CAMERA = CameraModel.look_at(eye=(0.4, 0.25, 1.0), target=(0.4, 0.25, 0.0), width=WIDTH, height=HEIGHT,
                             fovy_deg=45.0)
F = CAMERA.fy  # pixels per metre at the table (1 m away)


def action(i: int, j: int) -> int:
    return i * COLS + j


def grid_state(values: np.ndarray, **extra) -> RopeState:
    """A hand-made RopeState whose values are given directly (grids derived from them)."""
    values = np.asarray(values, dtype=np.uint8)
    return RopeState(
        values=values,
        current_grid=(values >= 2).astype(np.uint8),
        target_grid=(values % 2).astype(np.uint8),
        current_path=extra.pop("current_path", None),
        target_path=extra.pop("target_path", np.zeros((0, 2))),
        **extra,
    )


def world_state(rope: np.ndarray, target: np.ndarray, *, ground_truth: bool = True) -> RopeState:
    """A RopeState rendered by CAMERA from world rope vertices (N, 3) and a world target (M, 2)."""
    target3 = np.column_stack([target, np.zeros(len(target))])
    current_px = CAMERA.project(rope)
    target_px = CAMERA.project(target3)
    current_mask = rasterize_path(current_px, width=WIDTH, height=HEIGHT, thickness_px=8.0)
    target_mask = rasterize_path(target_px, width=WIDTH, height=HEIGHT, thickness_px=8.0)
    current_grid = spatial_grid(current_mask, rows=ROWS, cols=COLS)
    target_grid = spatial_grid(target_mask, rows=ROWS, cols=COLS)
    return RopeState(
        values=combine_state(current_grid, target_grid),
        current_grid=current_grid,
        target_grid=target_grid,
        current_path=current_px,
        target_path=target_px,
        current_mask=current_mask,
        target_mask=target_mask,
        camera=CAMERA,
        ground_truth=GroundTruth(cable_vertices=rope) if ground_truth else None,
        target_world=target,
    )


def straight_rope(n: int = 31) -> np.ndarray:
    x = np.linspace(0.1, 0.7, n)
    return np.column_stack([x, np.full(n, 0.27), np.zeros(n)])


def displaced_end_target(rope: np.ndarray) -> np.ndarray:
    """The rope's own shape, except the last 5 vertices bent away (up to 0.1 m at the B end)."""
    target = rope[:, :2].copy()
    target[-5:, 1] -= 0.02 * np.arange(1, 6)
    return target


def snapshot(state: State) -> dict:
    out = {}
    for f in dataclasses.fields(state):
        value = getattr(state, f.name)
        out[f.name] = value.copy() if isinstance(value, np.ndarray) else value
    if isinstance(state, RopeState) and state.ground_truth is not None:
        out["vertices"] = np.array(state.ground_truth.cable_vertices, copy=True)
    return out


def assert_unchanged(state: State, before: dict) -> None:
    for name, value in before.items():
        now = state.ground_truth.cable_vertices if name == "vertices" else getattr(state, name)
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(now, value)
        else:
            assert now is value


def all_policies():
    return [RandomPolicy(action_space=SPACE), RandomFreePointPolicy(action_space=SPACE),
            PathOrderPolicy(action_space=SPACE), OraclePolicy(action_space=SPACE),
            OraclePolicy({"source": "perception"}, action_space=SPACE)]


# --- random and random_free_point --------------------------------------------------------------

def test_random_covers_the_space():
    policy = RandomPolicy(action_space=SPACE)
    state = State(values=np.zeros((ROWS, COLS), dtype=np.uint8))
    rng = np.random.default_rng(0)
    picks = {policy.act(state, rng=rng) for _ in range(3000)}
    assert picks == set(range(SPACE.n))
    assert not policy.learns


def test_random_free_point_only_picks_free_cells():
    values = np.zeros((ROWS, COLS), dtype=np.uint8)
    values[2, 3:9] = 3
    values[2, 9:12] = 2
    values[6, 4] = 2
    values[7, 0:5] = 1
    free = {action(2, 9), action(2, 10), action(2, 11), action(6, 4)}
    policy = RandomFreePointPolicy(action_space=SPACE)
    state = grid_state(values)
    picks = {policy.act(state, rng=np.random.default_rng(seed)) for seed in range(300)}
    assert picks == free


def test_random_free_point_fallbacks():
    policy = RandomFreePointPolicy(action_space=SPACE)
    values = np.zeros((ROWS, COLS), dtype=np.uint8)
    values[4, 2:5] = 3
    values[0, 0] = 1
    picks = {policy.act(State(values=values), rng=np.random.default_rng(seed)) for seed in range(100)}
    assert picks == {action(4, 2), action(4, 3), action(4, 4)}
    empty = State(values=np.zeros((ROWS, COLS)))
    picks = {policy.act(empty, rng=np.random.default_rng(seed)) for seed in range(2000)}
    assert len(picks) > 100 and picks <= set(range(SPACE.n))


def test_random_free_point_needs_the_grid_shape():
    policy = RandomFreePointPolicy(action_space=SPACE)
    with pytest.raises(InvalidInputError, match=r"\(16, 10\)"):
        policy.act(State(values=np.zeros((16, 10))), rng=np.random.default_rng(0))
    flat = RandomFreePointPolicy(action_space=DiscreteSpace(160))
    with pytest.raises(InvalidInputError, match="grid action space"):
        flat.act(State(values=np.zeros((ROWS, COLS))), rng=np.random.default_rng(0))


# --- path_order ----------------------------------------------------------------------------------

def row_path(row: int) -> np.ndarray:
    """16 key points along grid row ``row``, one per column centre, from A on the left."""
    return np.column_stack([np.arange(COLS) * 40.0 + 20.0, np.full(COLS, row * 40.0 + 20.0)])


def test_path_order_picks_the_first_free_key_point():
    values = np.zeros((ROWS, COLS), dtype=np.uint8)
    values[5, :] = 2
    values[5, 0:3] = 3
    values[5, 7] = 3
    path = row_path(5)
    state = grid_state(values, current_path=path, target_path=path.copy(), camera=CAMERA)
    policy = PathOrderPolicy(action_space=SPACE)
    assert policy.act(state, rng=np.random.default_rng(0)) == action(5, 3)
    # the same from the other end: A is now on the right
    reversed_state = dataclasses.replace(state, current_path=path[::-1].copy())
    assert policy.act(reversed_state, rng=np.random.default_rng(0)) == action(5, 15)


def test_path_order_when_everything_overlaps_uses_the_projected_target():
    values = np.zeros((ROWS, COLS), dtype=np.uint8)
    values[5, :] = 3
    values[7, 4] = 1
    current = row_path(5)
    target = current.copy()
    target[4, 1] = 7 * 40.0 + 20.0  # key point 4 should go two rows down
    # the target is given from its B end: orient_like must flip it
    state = grid_state(values, current_path=current, target_path=target[::-1].copy(), camera=CAMERA)
    policy = PathOrderPolicy(action_space=SPACE)
    assert policy.act(state, rng=np.random.default_rng(0)) == action(5, 4)


def test_path_order_falls_back_to_free_points_and_needs_an_image_size():
    values = np.zeros((ROWS, COLS), dtype=np.uint8)
    values[3, 3] = 2
    values[3, 4] = 3
    policy = PathOrderPolicy(action_space=SPACE)
    assert policy.act(grid_state(values), rng=np.random.default_rng(0)) == action(3, 3)
    assert policy.act(State(values=values), rng=np.random.default_rng(0)) == action(3, 3)
    path = row_path(3)
    no_size = grid_state(values, current_path=path, target_path=path.copy())
    with pytest.raises(InvalidInputError, match="image_size"):
        policy.act(no_size, rng=np.random.default_rng(0))
    sized = PathOrderPolicy({"image_size": [WIDTH, HEIGHT]}, action_space=SPACE)
    assert sized.act(no_size, rng=np.random.default_rng(0)) == action(3, 3)
    masked = dataclasses.replace(no_size, current_mask=np.zeros((HEIGHT, WIDTH), dtype=bool))
    assert policy.act(masked, rng=np.random.default_rng(0)) == action(3, 3)


# --- oracle --------------------------------------------------------------------------------------

def expected_cell_of(point: np.ndarray) -> int:
    """Hand-computed cell of a world point on the table for CAMERA."""
    u = WIDTH / 2 + F * (point[0] - 0.4)
    v = HEIGHT / 2 - F * (point[1] - 0.25)
    return action(int(v // 40), int(u // 40))


FARTHEST = {"lookahead": False}


def test_oracle_grasps_the_vertex_farthest_from_its_target():
    rope = straight_rope()
    state = world_state(rope, displaced_end_target(rope))
    policy = OraclePolicy(FARTHEST, action_space=SPACE)
    decision = policy.decide(state, rng=np.random.default_rng(0))
    assert decision.source == "ground_truth" and decision.index == 30
    assert decision.distance == pytest.approx(0.1)
    assert not decision.settled
    assert decision.action == expected_cell_of(rope[30]) == action(4, 11)
    assert policy.act(state, rng=np.random.default_rng(0)) == decision.action


def test_oracle_handles_orientation_and_other_point_counts():
    rope = straight_rope()
    target = displaced_end_target(rope)
    policy = OraclePolicy(FARTHEST, action_space=SPACE)
    flipped = world_state(rope, target[::-1].copy())
    assert policy.decide(flipped, rng=np.random.default_rng(0)).index == 30
    # the displaced end at A instead of B
    rope_rev = rope[::-1].copy()
    decision = policy.decide(world_state(rope_rev, target), rng=np.random.default_rng(0))
    assert decision.index == 0 and decision.action == expected_cell_of(rope_rev[0])
    # a denser target (61 points) pairs vertex k with target point ~2k
    dense = np.column_stack([np.interp(np.linspace(0, 30, 61), np.arange(31), target[:, i]) for i in (0, 1)])
    assert policy.decide(world_state(rope, dense), rng=np.random.default_rng(0)).index == 30


def test_oracle_perception_mode_and_fallback():
    rope = straight_rope()
    state = world_state(rope, displaced_end_target(rope))
    perception = OraclePolicy({"source": "perception"}, action_space=SPACE)
    decision = perception.decide(state, rng=np.random.default_rng(0))
    assert decision.source == "perception" and decision.index == 30
    assert decision.distance == pytest.approx(0.1 * F, rel=1e-6)
    assert decision.action == action(4, 11)
    no_truth = world_state(rope, displaced_end_target(rope), ground_truth=False)
    fallback = OraclePolicy(action_space=SPACE).decide(no_truth, rng=np.random.default_rng(0))
    assert fallback.source == "perception" and fallback.action == action(4, 11)
    no_path = dataclasses.replace(no_truth, current_path=None)
    last = OraclePolicy(action_space=SPACE).decide(no_path, rng=np.random.default_rng(0))
    assert last.source == "free_point" and no_path.values.reshape(-1)[last.action] == 2


def test_oracle_lookahead_moves_the_displaced_end_and_predicts_a_gain():
    rope = straight_rope()
    state = world_state(rope, displaced_end_target(rope))
    decision = OraclePolicy(action_space=SPACE).decide(state, rng=np.random.default_rng(0))
    assert decision.source == "ground_truth"
    assert decision.index is not None and decision.index >= 25  # a vertex of the displaced end
    assert state.values.reshape(-1)[decision.action] >= 2


def test_oracle_lookahead_falls_back_when_nothing_improves():
    rope = straight_rope()
    state = world_state(rope, rope[:, :2].copy())  # already matched: no move can raise rho
    with_lookahead = OraclePolicy(action_space=SPACE).decide(state, rng=np.random.default_rng(0))
    without = OraclePolicy(FARTHEST, action_space=SPACE).decide(state, rng=np.random.default_rng(0))
    assert with_lookahead == without


def test_oracle_on_a_matched_rope_still_returns_a_rope_cell():
    rope = straight_rope()
    state = world_state(rope, rope[:, :2].copy())
    decision = OraclePolicy(action_space=SPACE).decide(state, rng=np.random.default_rng(0))
    assert decision.settled and decision.distance == pytest.approx(0.0, abs=1e-12)
    assert state.values.reshape(-1)[decision.action] == 3


def test_oracle_lookahead_moves_the_displaced_a_end_too():
    rope = straight_rope()[::-1].copy()
    state = world_state(rope, displaced_end_target(straight_rope()))
    stiff = {"bends": [3.0], "shape_weight": 0.5, "tangle_penalty": 0.5}
    decision = OraclePolicy(stiff, action_space=SPACE).decide(state, rng=np.random.default_rng(0))
    assert decision.index is not None and decision.index <= 5  # the displaced end is now rope point 0


def test_oracle_lookahead_skips_cells_out_of_the_grippers_reach():
    rope = straight_rope()
    state = world_state(rope, displaced_end_target(rope))
    # the simulator's rope lies 5 cm from where perception saw it: no grasp point is within reach
    shifted = dataclasses.replace(state, ground_truth=GroundTruth(cable_vertices=rope + np.array([0.0, 0.05, 0.0])))
    lookahead = OraclePolicy(action_space=SPACE).decide(shifted, rng=np.random.default_rng(0))
    farthest = OraclePolicy(FARTHEST, action_space=SPACE).decide(shifted, rng=np.random.default_rng(0))
    assert lookahead == farthest
    generous = OraclePolicy({"reach_m": 0.1}, action_space=SPACE).decide(shifted, rng=np.random.default_rng(0))
    assert generous.index is not None


def test_oracle_config_rejects_an_empty_model_list():
    with pytest.raises(Exception, match="bends"):
        OraclePolicy({"bends": []}, action_space=SPACE)


# --- shared properties ---------------------------------------------------------------------------

@pytest.mark.parametrize("index", range(5))
def test_actions_are_in_the_space_and_states_are_not_mutated(index):
    policy = all_policies()[index]
    rope = straight_rope()
    states = [world_state(rope, displaced_end_target(rope)), world_state(rope, rope[:, :2].copy())]
    for state in states:
        before = snapshot(state)
        for seed in range(20):
            for explore in (True, False):
                assert SPACE.contains(policy.act(state, rng=np.random.default_rng(seed), explore=explore))
        assert_unchanged(state, before)
        assert policy.learns is False and policy.state_dict() == {}


def test_registration():
    """``random`` is the generic heuristic plugin's; the rope baselines are the rope task package's."""
    registry = ComponentRegistry()
    register_heuristic(registry)
    assert registry.names("policy") == ["random"]
    register_rope(registry)
    assert registry.names("policy") == ["oracle", "path_order", "random", "random_free_point"]
    expected = {"random": RandomPolicy, "random_free_point": RandomFreePointPolicy,
                "path_order": PathOrderPolicy, "oracle": OraclePolicy}
    for name, cls in expected.items():
        built = registry.build("policy", name, action_space=SPACE)
        assert type(built) is cls and built.registry_name == name
    oracle = registry.build("policy", "oracle", {"source": "perception", "tolerance_px": 1.0}, action_space=SPACE)
    assert oracle.config.source == "perception"
