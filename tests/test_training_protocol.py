"""The training protocol as the DLO paper runs it, on the real MuJoCo engine at small sizes.

- Reaching the curriculum threshold changes the goal and does not end the return: the transition
  bootstraps (truncated, not terminated), so the move that reaches it is worth more than a no-op
  (a two-state chain with the real tabular learner shows why that matters);
  ``train.terminal_at_threshold`` brings the old behaviour back.
- A goal change keeps the rope as it lies (``train.keep_scene``); off, every goal resets it.
- Recorded demonstrations replayed into a learner give it exactly what a live demonstration phase
  gives it; a log of another spec is refused in one line.
- SARSA, which needs the next action, learns through episodes cut at the threshold.
- ``evaluate.protocol: [paper]`` evaluates on the training goals.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from manipipe.core.demonstrations import DemonstrationLog, demonstration_key
from manipipe.core.errors import InputError
from manipipe.core.pipeline import Pipeline
from manipipe.core.protocols import Trainer, curriculum_threshold, evaluation_scenarios
from manipipe.core.spaces import DiscreteSpace
from manipipe.core.types import State, Transition
from manipipe.plugins.learners.tabular.q_learning import QLearningPolicy
from tests.test_pipeline_mujoco import SMALL, small_spec

pytest.importorskip("mujoco")

DQN = {"plugin": "dqn", "params": {"channels": 4, "conv_layers": 2, "batch_size": 4, "learn_starts": 2}}
LOW_THRESHOLD = {"threshold_start": 0.05, "threshold_end": 0.05, "threshold_step": 0.0}


def _spy(policy):
    """Keep every transition ``policy`` learns from (the real learner still learns from it)."""
    seen: list[Transition] = []
    learn = policy.learn

    def learn_and_keep(transition, **kwargs):
        seen.append(transition)
        return learn(transition, **kwargs)

    policy.learn = learn_and_keep
    return seen


def _train(spec, **trainer_args):
    pipe = Pipeline(spec)
    try:
        seen = _spy(pipe.policy)
        trainer = Trainer(pipe, spec.spec.train, **trainer_args)
        result = trainer.run()
        return pipe, trainer, result, seen
    finally:
        pipe.close()


def test_a_chain_with_a_terminal_at_the_threshold_values_reaching_it_below_a_no_op():
    """Eq. 3 pays >= k/2 per valid grasp, so cutting the return at the threshold makes reaching it worth less."""
    space = DiscreteSpace(2)
    reach, stay = 0, 1
    s0, s1 = State(values=np.array([0])), State(values=np.array([1]))

    def learned(terminal_at_threshold: bool) -> np.ndarray:
        policy = QLearningPolicy({"alpha": 0.5, "gamma": 0.5}, action_space=space)
        for _ in range(300):
            policy.learn(Transition(state=s0, action=reach, reward=10.0, next_state=s1,
                                    terminated=terminal_at_threshold, truncated=not terminal_at_threshold))
            policy.learn(Transition(state=s0, action=stay, reward=5.0, next_state=s0))
            policy.learn(Transition(state=s1, action=stay, reward=5.0, next_state=s1))
        return policy.action_values(s0)

    paper = learned(terminal_at_threshold=False)
    assert paper[reach] > paper[stay] + 1.0  # 15 against 12.5
    old = learned(terminal_at_threshold=True)
    assert old[reach] <= old[stay] + 1e-6  # 10 against 10: reaching the goal is no better than doing nothing


@pytest.mark.parametrize("terminal_at_threshold", [False, True])
def test_reaching_the_threshold_is_terminal_only_when_asked(terminal_at_threshold):
    spec = small_spec(policy=DQN, train={"demonstrations": 6, "autonomous": 0, "change_target_every": 3,
                                         "targets": 2, "terminal_at_threshold": terminal_at_threshold,
                                         **LOW_THRESHOLD})
    pipe, _, _, seen = _train(spec)
    task = pipe.task
    reached = [t for t in seen if task.progress(t.next_state) >= curriculum_threshold(spec.spec.train, 0)]
    assert reached, "the low threshold must be reached"
    for transition in reached:
        assert transition.terminated is terminal_at_threshold
        assert transition.truncated is (not terminal_at_threshold)  # either way the episode (goal) ends there


@pytest.mark.parametrize("keep_scene", [True, False])
def test_a_goal_change_keeps_the_rope_as_it_lies_unless_told_not_to(keep_scene):
    spec = small_spec(policy=DQN, train={"demonstrations": 6, "autonomous": 0, "change_target_every": 2,
                                         "targets": 3, "keep_scene": keep_scene, "threshold_start": 0.99,
                                         "threshold_end": 0.99})
    _, _, result, seen = _train(spec)
    assert len(result.episodes) == 3 and len(seen) == 6
    for end, start in ((seen[1], seen[2]), (seen[3], seen[4])):  # the last step of an episode, the next one's first
        same = np.array_equal(end.next_state.current_grid, start.state.current_grid) and np.allclose(
            end.next_state.ground_truth.cable_vertices, start.state.ground_truth.cable_vertices)
        assert same is keep_scene
        assert end.next_state.goal.name != start.state.goal.name  # the goal changed either way


def test_replayed_demonstrations_give_the_learner_what_the_live_phase_gives_it():
    spec = small_spec(policy=DQN, train={"demonstrations": 4, "autonomous": 2, "change_target_every": 2,
                                         "targets": 2, "updates_per_transition": 2, "learn_from_plans": True})
    key = demonstration_key(spec.spec.model_dump(mode="json"))
    recorded: list[DemonstrationLog] = []
    live_pipe, _, live, _ = _train(spec, record=DemonstrationLog(key=key), on_recorded=recorded.append)
    assert len(recorded) == 1 and recorded[0].transitions == 4
    replay_pipe, _, replayed, _ = _train(spec, demonstrations=recorded[0])
    assert replayed.transitions == live.transitions and replayed.planned == live.planned > 0
    assert replayed.metrics == live.metrics  # the learner's losses included: the same calls in the same order
    assert [e["final_rho"] for e in replayed.episodes] == [e["final_rho"] for e in live.episodes]
    a, b = live_pipe.policy.state_dict(), replay_pipe.policy.state_dict()
    assert all(torch.equal(a["loss_module"][k], b["loss_module"][k]) for k in a["loss_module"])


def test_a_demonstration_log_of_another_spec_is_refused(tmp_path):
    log = DemonstrationLog(key="0123456789abcdef")
    path = log.save(tmp_path / "demonstrations.ckpt")
    with pytest.raises(InputError, match="another spec"):
        DemonstrationLog.load(path, key="fedcba9876543210")
    assert DemonstrationLog.load(path, key="0123456789abcdef").episodes == []


def test_the_demonstration_key_ignores_the_learner_and_its_side_of_training():
    base = small_spec(policy=DQN, train={"demonstrations": 4}).spec.model_dump(mode="json")
    learner = small_spec(policy={"plugin": "q_learning"}, train={"demonstrations": 4, "autonomous": 50,
                                                                   "updates_per_transition": 8,
                                                                   "terminal_at_threshold": True})
    other_demos = small_spec(policy=DQN, train={"demonstrations": 5})
    assert demonstration_key(base) == demonstration_key(learner.spec.model_dump(mode="json"))
    assert demonstration_key(base) != demonstration_key(other_demos.spec.model_dump(mode="json"))


def test_sarsa_learns_through_episodes_cut_at_the_threshold():
    spec = small_spec(policy={"plugin": "sarsa"}, train={"demonstrations": 3, "autonomous": 3,
                                                         "change_target_every": 3, "targets": 2, **LOW_THRESHOLD})
    _, _, result, seen = _train(spec)
    assert result.transitions == 6
    assert all(t.next_action is not None for t in seen if not t.terminated)


def test_the_paper_protocol_evaluates_on_the_training_goals():
    spec = small_spec(train={"demonstrations": 1, "autonomous": 0, "targets": 3},
                      evaluate={**SMALL["evaluate"], "scenarios": 4, "protocol": ["paper", "held_out"]})
    pipe = Pipeline(spec)
    try:
        paper = evaluation_scenarios(pipe, spec.spec.evaluate, "paper")
        held_out = evaluation_scenarios(pipe, spec.spec.evaluate, "held_out")
        training = pipe.goals("train")[:3]
        assert [s.goal.name for s in paper] == [g.name for g in training] + [training[0].name]
        assert all(np.array_equal(s.goal.points, training[i % 3].points) for i, s in enumerate(paper))
        assert not any(np.array_equal(s.goal.points, g.points) for s in held_out for g in training)
        assert len({s.seed for s in paper} | {s.seed for s in held_out}) == 8  # new initial shapes for both
    finally:
        pipe.close()


def test_the_release_offset_planes_point_from_each_rope_cell_to_where_its_grasp_is_released():
    from manipipe.plugins.tasks.rope_reshape.dlo.grid import cell_of_pixel

    spec = small_spec(release={"plugin": "projection", "params": {"angle": "path_tangent"}})
    pipe = Pipeline(spec)
    try:
        scenario = evaluation_scenarios(pipe, spec.spec.evaluate)[0]
        _, _, state = pipe.reset(scenario)
        rows, cols = state.values.shape
        camera = state.camera
        cells = np.flatnonzero(state.valid_actions)
        assert cells.size >= 3
        for action in cells:
            grasp = pipe.representation.grasp_target(state, int(action))
            release = pipe.release_rule.release(state=state, grasp=grasp)
            ri, rj = cell_of_pixel(*map(float, release.pixel), height=camera.height, width=camera.width, rows=rows,
                                   cols=cols)
            i, j = grasp.cell
            assert state.features["release_drow"][i, j] * rows == pytest.approx(ri - i)
            assert state.features["release_dcol"][i, j] * cols == pytest.approx(rj - j)
        off_rope = ~state.valid_actions.reshape(rows, cols)
        assert not state.features["release_distance"][off_rope].any()
    finally:
        pipe.close()


def test_the_logged_truncation_is_the_training_episodes_end():
    # the task's own budget (max_steps 3) is shorter than a training episode (6): the flag must follow the episode
    spec = small_spec(policy=DQN, train={"demonstrations": 6, "autonomous": 6, "change_target_every": 6,
                                         "targets": 2, "threshold_start": 0.99, "threshold_end": 0.99})
    assert spec.spec.task.params["max_steps"] == 3
    records = []
    _, _, result, seen = _train(spec, on_step=lambda phase, policy, scenario, record: records.append(record))
    assert len(records) == len(seen) == 12
    lengths = [int(episode["steps"]) for episode in result.episodes]
    assert sum(lengths) == 12 and max(lengths) > 3, lengths  # an episode runs past the task's max_steps
    ends = set(np.cumsum(lengths) - 1)
    for index, record in enumerate(records):
        assert record.truncated == (index in ends and not seen[index].terminated), (index, lengths)
    assert [r.truncated for r in records] == [t.truncated for t in seen], "the log and the learner agree"
