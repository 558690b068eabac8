"""The conveyor task end to end on real engines: the oracle intercepts, failures are results with their reasons.

Pipelines built from ``examples/conveyor_q_learning_mujoco.yaml`` (real MuJoCo / PyBullet, the Panda,
OMPL RRT-Connect); the example's policy is swapped for the scripted oracle or fixed actions.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from manipipe.core.pipeline import Pipeline
from manipipe.core.spec import load_spec
from manipipe.core.testing import parametrize_with_checks
from manipipe.core.types import Scenario
from manipipe.plugins.tasks.conveyor.config import SPEEDS
from manipipe.plugins.tasks.conveyor.goals import ConveyorGoal
from manipipe.plugins.tasks.conveyor.oracle import ConveyorOraclePolicy
from manipipe.plugins.tasks.conveyor.perception import ProximityPerception
from manipipe.plugins.tasks.conveyor.release import BinRelease
from manipipe.plugins.tasks.conveyor.representation import PhaseTupleRepresentation
from manipipe.plugins.tasks.conveyor.state import ConveyorState
from manipipe.plugins.tasks.conveyor.task import ConveyorPickPlaceTask, random_test_case

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "conveyor_q_learning_mujoco.yaml"
BACKENDS = ("mujoco", "pybullet")


def _pipeline(backend: str, *overrides: str) -> Pipeline:
    return Pipeline(load_spec(EXAMPLE, overrides=[f"simulator.plugin={backend}", *overrides]))


@pytest.fixture(scope="module", params=BACKENDS)
def pipeline(request: pytest.FixtureRequest) -> Iterator[Pipeline]:
    built = _pipeline(request.param)
    yield built
    built.close()


def _goal(pipe: Pipeline, shape: str, speed: str, alignment: str) -> ConveyorGoal:
    task = pipe.task
    assert isinstance(task, ConveyorPickPlaceTask)
    goal = ConveyorGoal(name=f"{shape}-{speed}-{alignment}", shape=shape, speed=speed, alignment=alignment)
    pre_pick, pick = task.best_actions(goal)
    return ConveyorGoal(name=goal.name, shape=shape, speed=speed, alignment=alignment, best_pre_pick=pre_pick,
                        best_pick=pick)


def _episode(pipe: Pipeline, goal: ConveyorGoal, actions: tuple[int, int] | None = None, seed: int = 1) -> Any:
    scenario = Scenario(name=goal.name, goal=goal, seed=seed)
    if actions is None:
        oracle = pipe.build_policy("conveyor_oracle")
        return pipe.run_episode(scenario, policy=oracle, rng=np.random.default_rng(0), max_steps=3)
    _, _, state = pipe.reset(scenario)
    records = []
    for step, action in enumerate(actions):
        _, _, state, record = pipe.act(state, action, step=step)
        records.append(record)
        if record.terminated:
            break
    return state, records


@pytest.mark.parametrize("speed", SPEEDS)
def test_the_oracle_picks_and_places_a_cube_at_every_speed(pipeline: Pipeline, speed: str) -> None:
    episode = _episode(pipeline, _goal(pipeline, "cuboid", speed, "center"))
    assert episode.success, [(s.results, s.metrics) for s in episode.steps]
    assert len(episode.steps) == 2 and episode.steps[-1].reward == 1.0
    assert episode.steps[-1].metrics["placed"] == 1.0 and episode.steps[0].metrics["planning_time"] > 0


def test_a_wrong_lane_is_a_failed_grasp_not_an_exception(pipeline: Pipeline) -> None:
    goal = _goal(pipeline, "cuboid", "medium", "left")
    wrong_pick = 6  # the right lane, fingers across the belt
    state, records = _episode(pipeline, goal, (goal.best_pre_pick, wrong_pick))
    assert isinstance(state, ConveyorState) and state.phase == "failed" and records[-1].terminated
    assert records[-1].results["pick"].failure == "grasp_failed" and records[-1].reward == 0.0


def test_an_arm_too_slow_for_the_belt_misses() -> None:
    pipe = _pipeline("mujoco", "task.params.scene.speeds={slow: 0.05, medium: 0.1, fast: 0.8}")
    try:
        goal = _goal(pipe, "cuboid", "fast", "center")
        state, records = _episode(pipe, goal, (goal.best_pre_pick + 2, goal.best_pick))  # the highest pre-pick
        assert state.phase == "failed"
        assert records[-1].results["pick"].failure == "missed", records[-1].results["pick"].message
    finally:
        pipe.close()


def test_a_release_outside_the_bin_drops_the_object() -> None:
    pipe = _pipeline("mujoco", "release.params.position=[0.3, -0.1, 0.3]")
    try:
        goal = _goal(pipe, "cuboid", "slow", "center")
        state, records = _episode(pipe, goal, (goal.best_pre_pick, goal.best_pick))
        assert state.phase == "grasped" and records[-1].reward == 0.5
        assert records[-1].results["place"].failure == "dropped"
    finally:
        pipe.close()


def test_a_plan_out_of_time_is_plan_timeout() -> None:
    pipe = _pipeline("mujoco", "planner.params.time_limit=0.000001", "planner.params.simplify=false")
    try:
        goal = _goal(pipe, "cuboid", "slow", "center")
        state, records = _episode(pipe, goal, (goal.best_pre_pick,))
        assert state.phase == "failed" and records[-1].terminated
        assert records[-1].results["pre_pick"].failure == "plan_timeout"
    finally:
        pipe.close()


def test_negative_bonus_rewards_the_hand_marked_coordinates() -> None:
    pipe = _pipeline("mujoco", "task.params.reward=negative_bonus")
    try:
        goal = _goal(pipe, "cuboid", "medium", "right")
        _, best = _episode(pipe, goal, (goal.best_pre_pick, goal.best_pick))
        assert [r.reward for r in best] == [1.0, 2.0]  # bonus, then placed + bonus
        _, wrong = _episode(pipe, goal, (goal.best_pre_pick + 1, 0))
        assert [r.reward for r in wrong] == [0.0, -1.0]  # no bonus, then a complete failure
    finally:
        pipe.close()


def test_random_test_cases_follow_the_papers_recipe() -> None:
    rng = np.random.default_rng(0)
    one = random_test_case(1, 50, rng)
    counts = {a: sum(g.alignment == a for g in one) for a in ("left", "center", "right")}
    assert sorted(counts.values()) == [16, 17, 17]
    four = random_test_case(4, 50, rng)
    assert sum(g.shape == "sphere" for g in four) >= 20
    assert random_test_case(2, 50, np.random.default_rng(3)) == random_test_case(2, 50, np.random.default_rng(3))


def test_a_perception_calibrated_for_another_cell_is_refused() -> None:
    with pytest.raises(Exception, match=r"calibrated for another cell.*belt_height"):
        _pipeline("mujoco", "perception.params.belt_height=0.2").goals("train")


@parametrize_with_checks([ConveyorPickPlaceTask(), ProximityPerception(), PhaseTupleRepresentation(), BinRelease(),
                          ConveyorOraclePolicy(action_space=PhaseTupleRepresentation().action_space)])
def test_conveyor_components_pass_the_contract_kit(component: Any, check: Any) -> None:
    check(component)


def test_the_two_examples_differ_only_in_simulator_and_policy_and_every_pairing_validates(
        repo: Path, cli: Any) -> None:
    import yaml

    a = yaml.safe_load((repo / "examples" / "conveyor_q_learning_mujoco.yaml").read_text())
    b = yaml.safe_load((repo / "examples" / "conveyor_sarsa_pybullet.yaml").read_text())
    assert (a["simulator"]["plugin"], a["policy"]["plugin"]) == ("mujoco", "q_learning")
    assert (b["simulator"]["plugin"], b["policy"]["plugin"]) == ("pybullet", "sarsa")
    b["simulator"]["plugin"], b["policy"]["plugin"] = "mujoco", "q_learning"
    assert a == b
    for simulator, policy in (("pybullet", "q_learning"), ("mujoco", "sarsa")):
        code, out, err = cli("validate", str(repo / "examples" / "conveyor_q_learning_mujoco.yaml"),
                             "-o", f"simulator.plugin={simulator}", "-o", f"policy.plugin={policy}")
        assert code == 0 and "ok" in out, err
