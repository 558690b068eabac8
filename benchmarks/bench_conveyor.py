"""The conveyor application's hot paths: one whole episode per engine, the proximity perception, a pre-pick plan.

Groups:

* ``conveyor_episode``: one episode of the oracle (a cuboid in the centre lane at medium speed:
  wait for the beams' signal, plan and move to the pre-pick coordinate, descend, intercept, lift,
  plan to the bin, release, land) on MuJoCo and on PyBullet, the Panda and OMPL RRT-Connect as in
  ``examples/conveyor_q_learning_mujoco.yaml``. Each setup records the episode's simulated seconds
  per wall second and whether it placed the object.
* ``conveyor_perception``: ``proximity`` on the recorded time series of a pass (33 beams, 4 ms),
  next to :func:`~manipipe.plugins.tasks.conveyor.sensing.detect_passage` alone (the
  classification's overhead is the ratio).
* ``conveyor_plan``: one pre-pick plan from the ready pose (RRT-Connect, simplified, resolution
  0.005) on MuJoCo: the latency the belt runs through (the task charges ``planning_latency``).

The paper's success targets (Q-learning >= 97 %, SARSA >= 90 % over the random test cases) are
measured by the protocol (``make conveyor-tables``), not here: one number needs hours of episodes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from benchmarks.common import Benchmark, Prepared

if TYPE_CHECKING:
    from manipipe.core.pipeline import Pipeline
    from manipipe.core.types import Observation

PACKAGES = ("mujoco", "pybullet", "ompl", "trimesh")
"""Distributions whose versions the runner records for this module."""

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "conveyor_q_learning_mujoco.yaml"


def _pipeline(simulator: str) -> Pipeline:
    from manipipe.core.pipeline import Pipeline
    from manipipe.core.spec import load_spec

    return Pipeline(load_spec(EXAMPLE, overrides=[f"simulator.plugin={simulator}"]))


def _episode(simulator: str) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        from manipipe.core.types import Scenario
        from manipipe.plugins.tasks.conveyor.goals import ConveyorGoal

        pipe = _pipeline(simulator)
        oracle = pipe.build_policy("conveyor_oracle")
        goal = ConveyorGoal(name="cuboid-medium-center", shape="cuboid", speed="medium", alignment="center",
                            best_pre_pick=3, best_pick=3)
        seeds = iter(range(int(rng.integers(1 << 20)), 1 << 30))

        def run() -> object:
            return pipe.run_episode(Scenario(name="bench", goal=goal, seed=next(seeds)), policy=oracle,
                                    rng=np.random.default_rng(0), max_steps=3)

        started = time.perf_counter()
        episode = run()
        wall = time.perf_counter() - started
        clock = float(episode.steps[-1].metrics["clock"])
        return Prepared(func=run, info={"placed": bool(episode.success), "sim_s": round(clock, 3),
                                        "sim_per_wall": round(clock / wall, 1)})

    return setup


def _pass_observation() -> Observation:
    from manipipe.core.types import Observation
    from manipipe.plugins.tasks.conveyor.config import ConveyorSceneConfig
    from manipipe.plugins.tasks.conveyor.contract_examples import cuboid_pass
    from manipipe.plugins.tasks.conveyor.scene import ConveyorCell

    cell = ConveyorCell(ConveyorSceneConfig())
    series = cuboid_pass(cell, lateral=0.09, speed=0.1, duration=4.0)
    return Observation(sensor_history=series, time=float(series.times[-1]))


def _perception(rng: np.random.Generator) -> Prepared:
    from manipipe.plugins.tasks.conveyor.perception import ProximityPerception

    observation, perception = _pass_observation(), ProximityPerception()
    seeded = np.random.default_rng(int(rng.integers(1 << 30)))
    percept = perception.perceive(observation, rng=seeded)
    return Prepared(func=lambda: perception.perceive(observation, rng=seeded),
                    info={"samples": len(observation.sensor_history or ()), "classes": [
                        percept.features.get("shape_class"), percept.features.get("speed_class"),
                        percept.features.get("alignment_class")]})


def _detect(rng: np.random.Generator) -> Prepared:
    from manipipe.plugins.tasks.conveyor.sensing import detect_passage

    del rng
    observation = _pass_observation()
    return Prepared(func=lambda: detect_passage(observation.sensor_history), info={})


def _plan(rng: np.random.Generator) -> Prepared:
    pipe = _pipeline("mujoco")
    scene, planner, task = pipe.scene, pipe.planner, pipe.task
    assert planner is not None
    robot = scene.robot
    from manipipe.plugins.tasks.conveyor.task import ConveyorPickPlaceTask

    assert isinstance(task, ConveyorPickPlaceTask)
    goals = [task.pre_pick_pose(k) for k in range(task.pre_pick_count)]
    start = robot.joint_positions()
    order = iter(rng.integers(len(goals), size=1 << 20).tolist())

    def solve() -> object:
        result = planner.plan(robot=robot, start=start, goal=goals[next(order)])
        if not result.solved:
            raise RuntimeError(f"pre-pick plan: {result.status.value}")
        return result

    return Prepared(func=solve, info={"coordinates": len(goals)})


def benchmarks() -> list[Benchmark]:
    """The conveyor benchmarks."""
    return [
        Benchmark(name="conveyor_episode_mujoco", group="conveyor_episode", setup=_episode("mujoco"),
                  params={"engine": "mujoco", "policy": "conveyor_oracle", "condition": "cuboid-medium-center"},
                  description="one conveyor episode (wait, pre-pick, intercept, place) on MuJoCo",
                  throughput_items=1, throughput_unit="episodes/s"),
        Benchmark(name="conveyor_episode_pybullet", group="conveyor_episode", setup=_episode("pybullet"),
                  params={"engine": "pybullet", "policy": "conveyor_oracle", "condition": "cuboid-medium-center"},
                  description="one conveyor episode on PyBullet", baseline="conveyor_episode_mujoco",
                  throughput_items=1, throughput_unit="episodes/s"),
        Benchmark(name="conveyor_detect_passage", group="conveyor_perception", setup=_detect,
                  params={"beams": 33, "period_ms": 4}, description="detect_passage on a 4 s series"),
        Benchmark(name="conveyor_proximity", group="conveyor_perception", setup=_perception,
                  params={"beams": 33, "period_ms": 4}, description="the proximity perception on the same series",
                  baseline="conveyor_detect_passage"),
        Benchmark(name="conveyor_pre_pick_plan", group="conveyor_plan", setup=_plan,
                  params={"planner": "RRTConnect", "simplify": True, "resolution": 0.005},
                  description="one pre-pick plan from the ready pose on MuJoCo"),
    ]
