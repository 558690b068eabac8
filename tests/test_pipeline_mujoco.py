"""The closed loop on the real MuJoCo engine at small sizes: episodes, void grasps, runs, Gymnasium, TorchRL."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from manipipe.core.pipeline import Pipeline
from manipipe.core.protocols import Trainer, evaluate, evaluation_scenarios, train
from manipipe.core.seeding import spawn_rng
from manipipe.core.spec import load_spec_text
from manipipe.core.types import Scenario

SCENE = {
    "rope": {"segments": 10, "length": 0.4, "radius": 0.01},
    "camera": {"width": 160, "height": 100},
    "settle": {"max_time": 1.0},
    "gripper": {"reach": 0.025},  # 4 cm segments: every rope point is within 2 cm of a vertex
}
"""The small rope scene every spec of this module runs in (the task's ``scene`` params)."""

SMALL = {
    "name": "small_rope",
    "seed": 3,
    "simulator": {"plugin": "mujoco"},
    "perception": {"plugin": "threshold", "params": {"open_kernel": 0, "min_area_px": 10}},
    "representation": {"plugin": "grid_path", "params": {"target_width_m": 0.02}},
    "policy": {"plugin": "oracle"},
    "release": {"plugin": "projection"},
    "task": {"plugin": "rope_reshape", "params": {"library_size": 4, "max_steps": 3, "scene": SCENE}},
    "evaluate": {"scenarios": 2, "max_steps": 2, "milestones": [1, 2], "baselines": ["random"], "figures": 1},
}


def small_spec(**changes):
    """:data:`SMALL` with whole sections replaced; a replaced task keeps the small scene unless it names one."""
    data = json.loads(json.dumps(SMALL))
    for key, value in changes.items():
        data[key] = value
    data["task"].setdefault("params", {}).setdefault("scene", SCENE)
    return load_spec_text(yaml.safe_dump(data), file="<small spec>")


@pytest.fixture(scope="module")
def pipeline():
    pipe = Pipeline(small_spec())
    yield pipe
    pipe.close()


def test_an_episode_runs_through_the_loop(pipeline):
    scenario = evaluation_scenarios(pipeline, pipeline.resolved.spec.evaluate)[0]
    episode = pipeline.run_episode(scenario, rng=spawn_rng(0, "test"), max_steps=2, keep_frames=True)
    assert 1 <= len(episode.steps) <= 2
    for record in episode.steps:
        assert record.fault is None
        assert 0.0 <= record.metrics["rho_before"] <= 1.0 and 0.0 <= record.metrics["rho_after"] <= 1.0
        assert np.isfinite(record.reward)
        assert record.grasp.world is not None and record.release.world is not None
        assert record.sim_time > 0
    assert len(episode.frames) == len(episode.steps) + 1
    truth = pipeline.scene.observe().ground_truth
    assert truth is not None and np.all(np.isfinite(truth.cable_vertices))


def test_a_void_grasp_is_reported_with_reward_zero(pipeline):
    goal = pipeline.goals("train")[0]
    _, _, state = pipeline.reset(Scenario(name="void", goal=goal, seed=5))
    empty = np.flatnonzero(state.values.reshape(-1) == 0)
    assert empty.size
    _, _, next_state, record = pipeline.act(state, int(empty[0]), goal)
    assert record.void_grasp and "pick" in record.results and record.results["pick"].failure == "void_grasp"
    assert "drop" not in record.results and record.reward == 0.0 and record.fault is None
    assert next_state.values.shape == state.values.shape


def test_the_oracle_improves_overlap_on_average(pipeline):
    goal = pipeline.goals("train")[1]
    gains = []
    for seed in (11, 12):
        _, _, state = pipeline.reset(Scenario(name="gain", goal=goal, seed=seed))
        action = pipeline.policy.act(state, rng=spawn_rng(seed, "oracle"))
        _, _, _, record = pipeline.act(state, action, goal)
        assert not record.void_grasp
        gains.append(record.metrics["rho_after"] - record.metrics["rho_before"])
    assert np.mean(gains) > 0


def test_training_protocol_with_q_learning_learns():
    resolved = small_spec(policy={"plugin": "q_learning"},
                          train={"demonstrations": 2, "autonomous": 2, "change_target_every": 2, "targets": 2})
    pipe = Pipeline(resolved)
    try:
        result = train(pipe, resolved.spec.train)
        assert result.transitions == 4
        assert [m["phase"] for m in result.metrics] == ["demonstration"] * 2 + ["autonomous"] * 2
        assert all("td_error" in m for m in result.metrics)
        assert pipe.policy.state_dict()["values"].shape[0] >= 1
    finally:
        pipe.close()


def _q_learning_spec(**train_changes):
    return small_spec(policy={"plugin": "q_learning"}, evaluate={**SMALL["evaluate"], "baselines": []},
                      train={"demonstrations": 2, "autonomous": 2, "change_target_every": 2, "targets": 2,
                             "threshold_start": 0.99, "threshold_end": 0.99, **train_changes})


def _trained(resolved, **hooks):
    pipe = Pipeline(resolved)
    try:
        trainer = Trainer(pipe, resolved.spec.train, **hooks)
        result = trainer.run()
        return result, pipe.policy.state_dict(), pipe
    finally:
        pipe.close()


def test_evaluating_at_a_training_budget_matches_a_run_trained_to_it_and_leaves_training_unchanged():
    def evaluate_budget(trainer):
        return evaluate(trainer.pipeline, trainer.pipeline.resolved.spec.evaluate,
                        policies={"q_learning": trainer.learner})["q_learning"].records

    with_budget, learned, _ = _trained(_q_learning_spec(evaluate_at=[1]), evaluate_budget=evaluate_budget)
    without, learned_without, _ = _trained(_q_learning_spec())
    # Training goes on exactly as without the evaluation: same transitions, same learned values.
    assert with_budget.metrics == without.metrics
    np.testing.assert_array_equal(learned["values"], learned_without["values"])
    # One evaluation, at the first episode boundary at or after 1 transition (episodes of 2 here).
    assert [(e["points"], e["transitions"]) for e in with_budget.budget] == [([1], 2)]
    records = with_budget.budget[0]["records"]
    assert len(records) == SMALL["evaluate"]["scenarios"]
    # It is the evaluation of the learner trained on those 2 transitions alone.
    short = _q_learning_spec(autonomous=0)
    pipe = Pipeline(short)
    try:
        train(pipe, short.spec.train)
        assert evaluate(pipe, short.spec.evaluate, policies={"q_learning": pipe.policy})["q_learning"].records \
            == records
    finally:
        pipe.close()


def _budget_run(tmp_path, cli, evaluate_at: str, **evaluate) -> Path:
    """A q_learning run of 2 + 2 transitions evaluated on 1 scenario at ``evaluate_at``; its run directory."""
    spec = tmp_path / "small.yaml"
    data = json.loads(json.dumps(SMALL))
    data.update(policy={"plugin": "q_learning"}, train={"demonstrations": 2, "autonomous": 2, "targets": 2,
                                                         "change_target_every": 2, "threshold_start": 0.99,
                                                         "threshold_end": 0.99})
    data["evaluate"].update(scenarios=1, baselines=[], **evaluate)
    spec.write_text(yaml.safe_dump(data))
    code, _out, err = cli("run", str(spec), "--out", str(tmp_path / "runs"), "-o", f"train.evaluate_at={evaluate_at}")
    assert code == 0, err
    return next((tmp_path / "runs").iterdir())


def test_the_report_shows_success_against_training_budget(tmp_path, cli):
    run_dir = _budget_run(tmp_path, cli, "[1,2]")
    summary = json.loads((run_dir / "summary.json").read_text())
    curve = summary["train"]["budget_curve"]
    # Episodes of 2 transitions: one evaluation at 2 stands for both counts, then the final one at 4.
    assert [(row["transitions"], row["final"]) for row in curve] == [(2, False), (4, True)]
    assert curve[-1]["success_within"] == summary["evaluate"]["q_learning"]["success_within"]
    assert (run_dir / "figures" / "budget_curve.png").is_file()
    budget_episodes = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert [r["after_transitions"] for r in budget_episodes if r["type"] == "episode" and r["phase"] == "budget"] \
        == [curve[0]["transitions"]]
    report = (run_dir / "report.md").read_text()
    assert "### Success against training budget" in report and "| 4 (end) | 0 |" in report


def test_the_budget_curve_is_measured_on_the_main_protocols_scenarios(tmp_path, cli):
    run_dir = _budget_run(tmp_path, cli, "[1]", protocol=["paper", "held_out"])
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    budget = {r["scenario"] for r in rows if r["type"] == "transition" and r.get("phase") == "budget"}
    main = {r["scenario"] for r in rows if r["type"] == "transition" and r.get("phase") == "evaluate"
            and r.get("protocol", "paper") == "paper"}
    # The curve's points and its last one (the main evaluation) are on the same (paper) scenarios.
    assert budget and budget == main and all(name.startswith("paper-") for name in budget)


@pytest.mark.parametrize(("points", "message"), [("[3,2]", "ascending"), ("[4]", "not below the 4 training")])
def test_evaluate_at_outside_the_training_is_one_clear_line(tmp_path, cli, problem_line, points, message):
    spec = tmp_path / "small.yaml"
    data = json.loads(json.dumps(SMALL))
    data["train"] = {"demonstrations": 2, "autonomous": 2}
    spec.write_text(yaml.safe_dump(data))
    code, out, err = cli("validate", str(spec), "-o", f"train.evaluate_at={points}")
    assert code == 2
    lines = (out + err).strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "train" in lines[0], lines


def test_evaluation_is_deterministic_for_a_seed():
    def run():
        resolved = small_spec(evaluate={"scenarios": 1, "max_steps": 2, "milestones": [2], "baselines": []})
        pipe = Pipeline(resolved)
        try:
            results = evaluate(pipe, resolved.spec.evaluate, policies={"oracle": pipe.policy})
            return [(s.action, round(s.metrics["rho_after"], 9), s.reward) for s in results["oracle"].episodes[0].steps]
        finally:
            pipe.close()

    assert run() == run()


def test_an_evaluation_episode_depends_on_its_scenario_only(pipeline):
    """What ran before (other episodes, draws from perception's stream) changes no episode: each restarts every
    stream from its scenario, so evaluation episodes can run in any order and in any process."""
    spec = pipeline.resolved.spec.evaluate
    scenarios = evaluation_scenarios(pipeline, spec)
    policy = pipeline.build_policy("random")
    both = evaluate(pipeline, spec, policies={"random": policy}, scenarios=scenarios)["random"].records
    pipeline.perception_rng.random(1000)
    pipeline.run_episode(scenarios[0], policy=policy, rng=spawn_rng(5, "other"), max_steps=2)
    alone = evaluate(pipeline, spec, policies={"random": policy}, scenarios=scenarios,
                     done={"random": [None, both[1]]})["random"]
    assert alone.records == both and [e.scenario.name for e in alone.episodes] == [scenarios[0].name]
    for scenario in scenarios:
        pipeline.perception_rng.random(7)
        pipeline.reset(scenario)
        assert pipeline.perception_rng.bit_generator.state == spawn_rng(scenario.seed, "perception").bit_generator.state


def test_run_writes_the_run_directory(tmp_path, cli):
    spec = tmp_path / "small.yaml"
    spec.write_text(yaml.safe_dump(SMALL))
    code, out, err = cli("run", str(spec), "--out", str(tmp_path / "runs"), "-o", "evaluate.scenarios=1")
    assert code == 0, err
    run_dir = next((tmp_path / "runs").iterdir())
    assert f"run directory: {run_dir}" in out
    for name in ("spec.yaml", "run.json", "metrics.jsonl", "summary.json", "report.md"):
        assert (run_dir / name).is_file(), name
    records = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert {r["type"] for r in records} == {"transition", "episode"}
    summary = json.loads((run_dir / "summary.json").read_text())
    assert set(summary["evaluate"]) == {"oracle", "random"}
    figures = sorted(p.name for p in (run_dir / "figures").glob("*.png"))
    assert "success_rate.png" in figures and any(name.startswith("eval-000_oracle") for name in figures)
    report = (run_dir / "report.md").read_text()
    assert "| `oracle` |" in report and "| paper (DQN" in report
    assert summary["target_in_place"]["collected"] is True and len(summary["target_in_place"]["rho"]) == 1
    assert "Every target was collected from the simulated rope" in report and "Reachable at best" not in report


def test_gymnasium_env_checker_passes():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import manipipe.plugins.tasks.rope_reshape  # noqa: F401  (registers the environment)
    from manipipe.core.errors import InputError

    env = gym.make("manipipe/RopeReshape-v0", spec=small_spec())
    try:
        check_env(env.unwrapped, skip_render_check=True)
        assert env.spec is not None and env.spec.max_episode_steps == 3, "TimeLimit at the task's max_steps"
        obs, info = env.reset(seed=4)
        keys = set(info)
        assert {"rho", "step", "goal", "is_success", "action_mask", "void_grasp", "perception_failed", "fault",
                "metrics", "reward_rho_before"} == keys
        assert env.observation_space.contains(obs) and env.action_space.n == 160
        mask = info["action_mask"]
        assert mask.dtype == np.int8 and mask.shape == (160,) and 0 < mask.sum() < 160
        assert np.array_equal(mask.reshape(10, 16) == 1, np.isin(obs, (2, 3))), "the cells showing rope"
        ended, steps = False, 0
        while not ended:
            action = int(np.flatnonzero(info["action_mask"])[0])
            obs, reward, terminated, truncated, info = env.step(action)
            steps += 1
            assert set(info) == keys and env.observation_space.contains(obs) and np.isfinite(reward)
            assert isinstance(terminated, bool) and isinstance(truncated, bool)
            assert info["is_success"] == terminated or truncated
            ended = terminated or truncated
        assert steps <= 3
        with pytest.raises(InputError, match="the episode has ended"):
            env.unwrapped.step(0)
    finally:
        env.close()
    with pytest.raises(InputError, match="needs spec="):
        gym.make("manipipe/RopeReshape-v0")


def test_gymnasium_env_refuses_what_it_cannot_honour():
    import gymnasium as gym

    import manipipe.plugins.tasks.rope_reshape  # noqa: F401  (registers the environment)
    from manipipe.core.errors import InputError

    env = gym.make("manipipe/RopeReshape-v0", spec=small_spec(), overrides="seed=3")
    try:
        assert env.unwrapped.pipeline.resolved.spec.seed == 3, "one string is one override"
        names = [goal.name for goal in env.unwrapped.pipeline.goals("train")]
        for bad in (len(names), -1, "no-such-goal", True, 1.5):
            with pytest.raises(InputError, match="the goal is an index"):
                env.reset(seed=1, options={"goal": bad})
        with pytest.raises(InputError, match=r"unknown option.*frob"):
            env.reset(seed=1, options={"frob": 1})
        _, info = env.reset(seed=1, options={"goal": names[0]})
        assert info["goal"] == names[0]
    finally:
        env.close()
    shorter = gym.make("manipipe/RopeReshape-v0", spec=small_spec(), max_episode_steps=2)
    longer = gym.make("manipipe/RopeReshape-v0", spec=small_spec(), max_episode_steps=10)
    try:
        for env, budget in ((shorter, 2), (longer, 3)):
            _, info = env.reset(seed=1)
            for step in range(1, budget + 1):
                _, _, terminated, truncated, info = env.step(int(np.flatnonzero(info["action_mask"])[0]))
                if terminated:
                    break
                assert truncated == (step == budget), "the shorter of gym.make's limit and the task's budget ends it"
    finally:
        shorter.close()
        longer.close()


def test_torchrl_check_env_specs_passes():
    from torchrl.envs import GymWrapper
    from torchrl.envs.utils import check_env_specs

    from manipipe.plugins.tasks.rope_reshape.gym_env import RopeReshapeEnv

    env = GymWrapper(RopeReshapeEnv(small_spec()), categorical_action_encoding=True)
    try:
        check_env_specs(env, seed=2)
    finally:
        env.close()


def test_a_simulator_fault_is_a_failed_step_and_the_scene_recovers(pipeline):
    goal = pipeline.goals("train")[0]
    scenario = Scenario(name="fault", goal=goal, seed=21)
    _, _, state = pipeline.reset(scenario)
    action = pipeline.policy.act(state, rng=spawn_rng(0, "fault"))
    scene = pipeline.scene
    scene.data.qpos[:] = np.nan  # a blown-up state, as a diverging solver leaves it
    _, percept, _, record = pipeline.act(state, action, goal)
    assert record.fault is not None and record.truncated and not record.terminated
    assert record.reward == 0.0 and not percept.found
    assert not scene.health().ok
    _, _, again = pipeline.reset(scenario)  # the next episode resets it
    assert scene.health().ok and np.array_equal(again.values, state.values)


def test_settled_targets_are_shapes_the_rope_holds():
    """settle_targets: each target is the rope's own settled shape, so laying the rope in it again changes little."""
    raw_spec = small_spec(task={"plugin": "rope_reshape", "params": {"library_size": 4, "max_steps": 3,
                                                                      "settle_targets": False}})
    raw_pipeline = Pipeline(raw_spec)
    settled_pipeline = Pipeline(small_spec())
    try:
        raw = raw_pipeline.goals("evaluate-1")
        settled = settled_pipeline.goals("evaluate-1")
        assert [g.name for g in raw] == [g.name for g in settled]
        moved = [float(np.max(np.linalg.norm(a.points - b.points, axis=1))) for a, b in zip(raw, settled, strict=True)]
        assert max(moved) > 0.002  # the library shapes relax when the rope lies in them
        for goal in settled:
            observation = settled_pipeline.scene.reset(seed=5, scenario=Scenario(name="again", goal=goal,
                                                                                  initial=goal, seed=5))
            vertices = observation.ground_truth.cable_vertices[:, :2]
            # every vertex of the re-laid rope stays within 1 cm of the target it settled into
            distance = np.min(np.linalg.norm(vertices[:, None, :] - goal.points[None, :, :], axis=2), axis=1)
            assert distance.max() < 0.01, (goal.name, distance.max())
    finally:
        raw_pipeline.close()
        settled_pipeline.close()


def test_a_collected_target_is_what_the_camera_saw_of_the_rope_in_it(pipeline):
    """target_grid 'perceived': M* is the perceived image of the rope in the target, so that rope scores rho = 1."""
    from manipipe.plugins.tasks.rope_reshape.dlo.state import overlap_score

    goal = pipeline.goals("evaluate-1")[0]
    camera = pipeline.scene.goal_context().camera
    assert goal.mask is not None and goal.mask.shape == (camera.height, camera.width) and goal.mask.any()
    raw_pipeline = Pipeline(small_spec(task={"plugin": "rope_reshape", "params": {
        "library_size": 4, "max_steps": 3, "settle_targets": False}}))
    drawn_pipeline = Pipeline(small_spec(task={"plugin": "rope_reshape", "params": {
        "library_size": 4, "max_steps": 3, "target_grid": "drawn"}}))
    try:
        library = raw_pipeline.goals("evaluate-1")[0]
        assert library.mask is None and drawn_pipeline.goals("evaluate-1")[0].mask is None
        collected = pipeline.task.collect_goal(library, scene=pipeline.scene, perception=pipeline.perception, seed=77)
        # the rope laid out the way the target was collected is seen exactly as the target
        _, _, state = pipeline.reset(Scenario(name="as-collected", goal=collected, initial=library, seed=77))
        assert overlap_score(state.values) == 1.0
        assert np.array_equal(state.target_grid, state.current_grid)
    finally:
        raw_pipeline.close()
        drawn_pipeline.close()


def test_success_on_ground_truth_judges_the_true_rope_not_what_perception_saw():
    """success_on: ground_truth: a perception that sees the target where the rope is not cannot score a success."""
    from manipipe.core.types import Percept

    spec = small_spec(task={"plugin": "rope_reshape", "params": {"library_size": 4, "max_steps": 3,
                                                                  "success_on": "ground_truth"}})
    judged = Pipeline(spec)
    try:
        goals = judged.goals("evaluate-1")
        goal, other = goals[0], goals[1]
        assert goal.true_mask is not None and goal.true_mask.any()
        observation, _, in_place = judged.reset(Scenario(name="in-place", goal=goal, initial=goal, seed=77))
        assert judged.task.is_success(in_place) and judged.task.progress(in_place) > 0.9
        # the rope lies elsewhere, but a (wrong) percept shows it in the target
        observation, _, elsewhere = judged.reset(Scenario(name="elsewhere", goal=goal, initial=other, seed=77))
        fooled = Percept(found=True, mask=goal.mask, path=None, image_size=(160, 100))
        seen = judged.representation.represent(fooled, goal=goal, observation=observation)
        from manipipe.plugins.tasks.rope_reshape.dlo.state import overlap_score

        assert overlap_score(seen.values) == 1.0  # what perception saw: a rope in the target
        assert not judged.task.is_success(seen)  # the truth: it is not
        assert judged.task.progress(seen) == judged.task.progress(elsewhere) < 0.9
        perceived = Pipeline(small_spec())
        try:
            assert perceived.task.is_success(seen)  # the paper's rule counts what perception saw
        finally:
            perceived.close()
    finally:
        judged.close()


@pytest.mark.parametrize("success_on", ["perceived", "ground_truth"])
def test_a_drawn_target_bounds_success_only_where_success_is_judged_on_it(success_on):
    """target_grid: drawn: the in-place ceiling holds for the perceived grid, not for the simulator's collected one."""
    spec = small_spec(task={"plugin": "rope_reshape", "params": {
        "library_size": 4, "max_steps": 3, "success_on": success_on, "target_grid": "drawn"}})
    pipe = Pipeline(spec)
    try:
        scenarios = evaluation_scenarios(pipe, spec.spec.evaluate)
        extras = pipe.task.evaluation_extras(scenarios=scenarios, reset=lambda s: pipe.reset(s)[2], seed=5)
        tip = extras["target_in_place"]
        assert tip["collected"] == (success_on == "ground_truth")
        states = [pipe.reset(Scenario(name="in-place", goal=s.goal, initial=s.goal, seed=77))[2] for s in scenarios]
        assert all(0.0 <= r <= 1.0 for r in tip["rho"]) and len(tip["rho"]) == len(scenarios)
        if success_on == "ground_truth":  # scored against the collected target's true mask: the rope laid in it fits
            assert all(pipe.task.progress(state) > 0.9 for state in states)
        note = pipe.task.report_notes({"target_in_place": tip})[0]
        assert ("no policy can solve more" in note) == (success_on == "perceived")
    finally:
        pipe.close()


def test_the_oracle_plans_with_the_simulator_and_leaves_the_scene_as_it_was(pipeline):
    from manipipe.core.simulated_model import SimulatedTransitionModel
    from manipipe.plugins.tasks.rope_reshape.baselines.oracle import OraclePolicy

    goal = pipeline.goals("train")[2]
    _, _, state = pipeline.reset(Scenario(name="plan", goal=goal, seed=31))
    assert isinstance(pipeline.policy.model, SimulatedTransitionModel) and pipeline.policy.model.available
    oracle = OraclePolicy({"plateau_branches": 0}, action_space=pipeline.action_space)
    model = SimulatedTransitionModel(pipeline)
    oracle.bind_model(model)
    vertices = pipeline.scene.vertices().copy()
    rng_state = pipeline.perception_rng.bit_generator.state
    decision = oracle.decide(state, rng=spawn_rng(0, "plan"))
    assert decision.source == "simulator"
    graspable = np.flatnonzero(state.values.reshape(-1) >= 2)
    assert model.predictions == len(graspable)
    # deciding moved nothing: same rope, same perception RNG
    assert np.array_equal(pipeline.scene.vertices(), vertices)
    assert pipeline.perception_rng.bit_generator.state == rng_state
    outcomes = {int(a): model.predict(state, int(a)) for a in graspable}
    values = {a: p.metrics["rho_after"] + (1.0 if p.terminated else 0.0) for a, p in outcomes.items() if not p.failed}
    assert decision.action in values and values[decision.action] == max(values.values())
    # the prediction is what acting does
    _, _, _, record = pipeline.act(state, decision.action, goal)
    assert record.metrics["rho_after"] == outcomes[decision.action].metrics["rho_after"]
    # candidates: only the best cells by the drag model are simulated
    capped = OraclePolicy({"plateau_branches": 0, "candidates": 2}, action_space=pipeline.action_space)
    capped_model = SimulatedTransitionModel(pipeline)
    capped.bind_model(capped_model)
    _, _, state = pipeline.reset(Scenario(name="plan", goal=goal, seed=31))
    assert capped.decide(state, rng=spawn_rng(0, "plan")).source == "simulator"
    assert capped_model.predictions == 2 and len(capped.planned) == 2
    capped.act(state, rng=spawn_rng(0, "plan"))  # each decision starts its own list
    assert len(capped.planned) == 2 and {a for _, a, _ in capped.planned} <= set(graspable.tolist())
    # without a simulator the oracle falls back to its drag model
    oracle.bind_model(None)
    assert oracle.decide(state, rng=spawn_rng(0, "plan")).source != "simulator"


def test_learning_from_the_demonstrators_plans_stores_its_simulated_alternatives():
    resolved = small_spec(policy={"plugin": "dqn", "params": {"channels": 4, "conv_layers": 2, "batch_size": 4,
                                                              "learn_starts": 1000}},
                          train={"demonstrations": 2, "autonomous": 1, "change_target_every": 2, "targets": 1,
                                 "learn_from_plans": True})
    pipe = Pipeline(resolved)
    try:
        trainer_result = train(pipe, resolved.spec.train)
        learner = pipe.policy
        assert trainer_result.transitions == 3 and trainer_result.planned > 0
        # every acted transition (the autonomous one too) plus the demonstrator's alternatives
        assert len(learner.buffer) == 3 + trainer_result.planned
        assert learner.step == 3  # only acted transitions advance the learner's schedules
        stored = learner.buffer.storage.get(list(range(len(learner.buffer))))
        assert int(stored["demonstration"].sum()) == 2  # alternatives are not demonstrations
        assert len(set(stored["action"].tolist())) > 2  # they cover other cells than the two acted
    finally:
        pipe.close()


def test_perception_hears_every_action_and_a_lookahead_leaves_its_memory_as_it_was(pipeline, monkeypatch):
    from manipipe.core.simulated_model import SimulatedTransitionModel
    from manipipe.core.types import ActionOutcome

    goal = pipeline.goals("train")[1]  # collecting a target starts an episode of the perception too
    perception = pipeline.stepper.perception
    heard: list[ActionOutcome] = []
    memory = {"outcomes": 0, "episodes": 0}
    monkeypatch.setattr(perception, "begin_episode", lambda: memory.update(outcomes=0, episodes=memory["episodes"] + 1))

    def observe(outcome: ActionOutcome) -> None:
        heard.append(outcome)
        memory["outcomes"] += 1

    monkeypatch.setattr(perception, "observe_outcome", observe)
    monkeypatch.setattr(perception, "memory_state", lambda: dict(memory))
    monkeypatch.setattr(perception, "load_memory_state", lambda state: memory.update(state))
    _, _, state = pipeline.reset(Scenario(name="heard", goal=goal, seed=41))
    assert memory == {"outcomes": 0, "episodes": 1}  # a reset starts the perception's episode
    graspable = np.flatnonzero(state.values.reshape(-1) >= 2)
    missed = int(np.flatnonzero(state.values.reshape(-1) == 0)[0])  # a cell with no rope in it
    _, _, _, record = pipeline.act(state, int(graspable[0]), goal)
    outcome = heard[-1]
    assert outcome.grasp == record.grasp and outcome.release == record.release and memory["outcomes"] == 1
    assert outcome.void_grasp == any(r.failure == "void_grasp" for r in record.results.values())
    assert outcome.completed == (bool(record.results) and all(r.success for r in record.results.values()))
    _, _, _, empty = pipeline.act(state, missed, goal)
    assert empty.results["pick"].failure == "void_grasp"  # the gripper closed on the table
    assert heard[-1].void_grasp and not heard[-1].completed and memory["outcomes"] == 2
    # a simulated step is heard inside its branch and forgotten after it
    model = SimulatedTransitionModel(pipeline.stepper)
    before = dict(memory)
    with model.branch(state, int(graspable[0])):
        assert memory["outcomes"] == before["outcomes"] + 1
    assert memory == before


def _remembering(perception, monkeypatch) -> dict[str, int]:
    """Give ``perception`` a memory: the outcomes it heard since its episode began."""
    memory = {"heard": 0}
    monkeypatch.setattr(perception, "begin_episode", lambda: memory.update(heard=0))
    monkeypatch.setattr(perception, "observe_outcome", lambda outcome: memory.update(heard=memory["heard"] + 1))
    monkeypatch.setattr(perception, "memory_state", lambda: dict(memory))
    monkeypatch.setattr(perception, "load_memory_state", lambda state: memory.update(state or {"heard": 0}))
    return memory


def test_a_kept_rope_keeps_the_perceptions_memory_across_goals_an_evaluation_and_a_checkpoint(monkeypatch):
    def evaluate_budget(trainer):
        return evaluate(trainer.pipeline, trainer.pipeline.resolved.spec.evaluate,
                        policies={"q_learning": trainer.learner})["q_learning"].records

    def heard(**changes):
        resolved = _q_learning_spec(demonstrations=6, autonomous=0, change_target_every=3, checkpoint_every=3,
                                    **changes)  # evaluation episodes of 2 steps: shorter than a goal's 3
        pipe = Pipeline(resolved)
        try:
            memory = _remembering(pipe.stepper.perception, monkeypatch)
            seen: list[int] = []
            kept: list[tuple[dict, dict]] = []  # (checkpoint state, memory then) at each checkpoint on a kept rope

            def checkpoint(trainer):
                if trainer.state()["scene"] is not None:
                    kept.append((trainer.state(), dict(memory)))

            trainer = Trainer(pipe, resolved.spec.train, evaluate_budget=evaluate_budget, on_checkpoint=checkpoint,
                              on_step=lambda *args: seen.append(memory["heard"]))
            trainer.run()
            assert kept, "a checkpoint must be taken on a kept rope"
            state, then = kept[0]
            assert state["scene"]["perception"] == then and then["heard"] > 0  # it carries the memory
            memory.update(heard=-1)
            trainer.restore(state)
            assert memory == then
            return seen
        finally:
            pipe.close()

    straight = heard()
    assert straight == [1, 2, 3, 4, 5, 6]  # the second goal starts on the rope as it lies: nothing is forgotten
    assert heard(evaluate_at=[1]) == straight  # the evaluation after the first goal reset its scenes, not this
