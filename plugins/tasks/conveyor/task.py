"""The ``conveyor_pick_place`` task: pick objects moving on a belt, sensed by proximity beams only, into a bin.

The MDP of the paper (Sec. IV-A), with this project's coordinates:

1. *Initial phase* (no decision, :meth:`ConveyorPickPlaceTask.start_episode`): the arm waits at
   home until the beams' signal (the object has passed the gate and the downward row).
2. *Pre-pick* (decision 1): action ``k`` is pre-pick coordinate ``k``: the row over lane
   ``k // heights`` (left, centre, right) at height ``pre_pick_heights[k % heights]`` above the belt,
   over the pick row. The arm plans there with the planner (OMPL RRT-Connect) and moves; the belt
   runs on meanwhile, and each plan is charged ``planning_latency`` seconds of belt motion.
3. *Grasp & pick* (decision 2): action ``k`` is pick coordinate ``k // poses`` (the pick row across
   the belt at ``pick_x``: the three lanes, ``grasp_height`` above the belt) with grasp pose
   ``k % poses`` (gripper yaw ``grasp_yaws_deg``, 0 = fingers closing across the belt). The tool
   moves there on a straight line and waits, fingers open, for the object; the controller closes
   them when the sensors' estimates say its centre is between them.
4. *Place* (no decision): lift, plan to above the bin, open, let it land.

Outcomes: ``placed`` (success), ``grasped`` (held but not in the bin), ``failed``, with the cause
as the failing primitive's reason: ``missed`` (the arm was not at the pick row before the object
passed it), ``grasp_failed`` (in time, but nothing between the fingers), ``dropped`` (held, but
not in the bin), ``plan_timeout`` / ``plan_no_ik_solution`` / ... (no path). Rewards: ``paper`` =
1 placed, 0.5 grasped, 0 otherwise; ``negative_bonus`` = -1 for a complete failure (nothing
grasped), and +1 whenever the chosen coordinate is the hand-marked best one
(:meth:`ConveyorPickPlaceTask.best_actions`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, ClassVar, cast

import numpy as np

from manipipe.core.config import ComponentConfig
from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces.task import Task
from manipipe.core.types import (
    Execution,
    Goal,
    GoalContext,
    GraspTarget,
    PlanStatus,
    Pose,
    PrimitiveResult,
    PublishedResult,
    ReleaseTarget,
    Scenario,
    State,
)

from .config import ALIGNMENTS, SHAPES, SPEEDS, ConveyorConfig, Shape
from .examples_mixin import ConveyorContractExamples
from .goals import ConveyorGoal
from .scene import ConveyorCell
from .sensing import detect_passage
from .state import ConveyorState

if TYPE_CHECKING:
    from manipipe.core.interfaces.planner import Planner
    from manipipe.core.interfaces.primitive import MotionPrimitive
    from manipipe.core.interfaces.robot import Robot
    from manipipe.core.interfaces.simulator import Scene
    from manipipe.core.scenes.description import SceneDescription

__all__ = ["ConveyorPickPlaceTask", "confusion", "perception_metrics", "random_test_case"]

GRASP_HEIGHTS = {"jaco": 0.04, "panda": 0.025}
"""Each arm's tool-frame height over the belt at a pick: where its closed fingers hold a 5-6 cm object."""
_POLL = 0.02
"""Seconds between the controller's looks at the sensors while it waits for the signal."""
_LATE = 0.01
"""An object whose centre is this far (m) past the pick row when the tool gets there was missed."""


class ConveyorPickPlaceTask(ConveyorContractExamples, Task):
    """Pick-and-place from a conveyor belt with proximity sensing (see the module docstring)."""

    Config: ClassVar[type[ComponentConfig]] = ConveyorConfig
    progress_metric: ClassVar[str] = "outcome"
    progress_label: ClassVar[str] = "outcome (1 placed, 0.5 grasped)"
    success_description: ClassVar[str] = "the object is picked off the moving belt and placed in the bin"
    needs: ClassVar[frozenset[str]] = frozenset({"features:passage"})
    needs_planner: ClassVar[bool] = True

    def __init__(self, config: ComponentConfig | Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        self.cell = ConveyorCell(self.settings.scene)

    @property
    def settings(self) -> ConveyorConfig:
        """The typed config."""
        return cast(ConveyorConfig, self.config)

    # ------------------------------------------------------------------ coordinates
    @property
    def pre_pick_count(self) -> int:
        """Pre-pick coordinates: three lanes x the heights."""
        return len(ALIGNMENTS) * len(self.settings.pre_pick_heights)

    @property
    def pick_count(self) -> int:
        """Pick choices: three pick coordinates x the grasp poses."""
        return len(ALIGNMENTS) * len(self.settings.grasp_yaws_deg)

    def pre_pick_pose(self, action: int) -> Pose:
        """Pre-pick coordinate ``action``: over lane ``action // heights`` at height ``action % heights``."""
        heights = self.settings.pre_pick_heights
        lane, level = divmod(action, len(heights))
        return Pose.from_xyz_yaw(self.settings.scene.pick_x, self.cell.lanes[lane], self.cell.belt_top + heights[level])

    def pick_pose(self, action: int) -> Pose:
        """Pick choice ``action``: pick coordinate ``action // poses`` with grasp pose ``action % poses``."""
        yaws = self.settings.grasp_yaws_deg
        lane, pose = divmod(action, len(yaws))
        return Pose.from_xyz_yaw(self.settings.scene.pick_x, self.cell.lanes[lane],
                                 self.cell.belt_top + self.grasp_height, math.radians(yaws[pose]))

    @property
    def grasp_height(self) -> float:
        """The tool frame's height over the belt at a pick (the config's, else the arm's)."""
        given = self.settings.grasp_height
        return float(given) if given is not None else GRASP_HEIGHTS[self.settings.scene.arm]

    def best_actions(self, goal: ConveyorGoal, lateral: float | None = None) -> tuple[int, int]:
        """The hand-marked best (pre-pick, pick) actions for ``goal``.

        Over the object's lane, the lowest pre-pick, fingers closing across the belt (the
        ``conveyor_oracle``'s choice).

        Args:
            goal: the condition.
            lateral: the object's true lateral position (its nearest lane is taken), else the goal's lane.
        """
        lanes = self.cell.lanes
        lane = ALIGNMENTS.index(goal.alignment) if lateral is None else int(np.argmin([abs(y - lateral)
                                                                                          for y in lanes]))
        yaws = self.settings.grasp_yaws_deg
        pose = int(np.argmin([abs(((y + 90.0) % 180.0) - 90.0) for y in yaws]))
        heights = self.settings.pre_pick_heights
        return lane * len(heights) + int(np.argmin(heights)), lane * len(yaws) + pose

    # ------------------------------------------------------------------ scene and goals
    def scene_description(self, *, seed: int) -> SceneDescription:
        """The conveyor cell (nothing in it is random: the scenario draws the object's entry)."""
        del seed
        return self.cell.description()

    def _goals(self, *, context: GoalContext, rng: np.random.Generator) -> list[Goal]:
        self._check_perception(context.perception)
        s = self.settings
        if context.stream.startswith("evaluate") and s.test_case:
            goals = random_test_case(s.test_case, s.test_objects, rng)
        else:
            goals = [ConveyorGoal(name=f"{shape}-{speed}-{alignment}", shape=shape, speed=speed, alignment=alignment)
                     for shape in s.shapes for speed in s.speeds for alignment in s.alignments]
        marked = []
        for goal in goals:
            pre_pick, pick = self.best_actions(goal)
            marked.append(dataclasses.replace(goal, best_pre_pick=pre_pick, best_pick=pick))
        return list(marked)

    def _check_perception(self, perception: Any) -> None:
        """Refuse a ``proximity`` perception calibrated for another cell (it would misclassify every pass)."""
        from .perception import ProximityPerception

        if not isinstance(perception, ProximityPerception):
            return
        mine, theirs = self.settings.scene, perception.settings
        heights: dict[Shape, float] = {"cuboid": mine.cuboid[2], "cylinder": mine.cylinder[1],
                                       "sphere": 2 * mine.sphere}
        checks = {"belt_height": (mine.belt_height, theirs.belt_height),
                  "lane_offset": (mine.lane_offset, theirs.lane_offset)}
        checks |= {f"speeds.{k}": (v, theirs.speeds[k]) for k, v in mine.speeds.items()}
        checks |= {f"heights.{k}": (v, theirs.heights[k]) for k, v in heights.items()}
        wrong = [f"perception.params.{name}: {b:g} (the scene's is {a:g})" for name, (a, b) in checks.items()
                 if abs(a - b) > 1e-9]
        if wrong:
            raise InvalidInputError(f"{self.registry_name}: the proximity perception is calibrated for another cell: "
                                    + "; ".join(wrong))

    def start_episode(self, *, scene: Scene, scenario: Scenario) -> Execution:
        """The initial phase: the arm waits at home until an object has passed the beams (or ``max_wait``).

        The controller watches the downward row's current readings (cheap) and reads the whole time
        series once the row has seen something and is clear again.
        """
        waited = 0.0
        limit = self.settings.max_wait
        seen = False
        while waited < limit:
            reading = scene.read_sensors()
            row = [float(v[0]) for name, v in reading.sensors.items() if name.startswith("array_")]
            under = any(v >= 0.0 for v in row)
            seen = seen or under
            if seen and not under:
                passage = detect_passage(reading.sensor_history)
                if passage is not None and passage.complete:
                    return Execution(sim_time=waited, controller={"phase": "pre_pick", "waited": round(waited, 6)})
            waited += scene.advance(_POLL)
        return Execution(sim_time=waited, controller={"phase": "failed", "failure": "no_signal",
                                                      "waited": round(waited, 6)})

    # ------------------------------------------------------------------ one decision
    def _execute(self, *, state: State, grasp: GraspTarget, release: ReleaseTarget, scene: Scene,
                 primitives: Mapping[str, MotionPrimitive], planner: Planner | None) -> Execution:
        del primitives
        if not isinstance(state, ConveyorState):
            raise InvalidInputError(f"{self.registry_name}: needs a ConveyorState (representation 'phase_tuple'), "
                                    f"got {type(state).__name__}")
        if state.terminal:
            return Execution(controller=dict(state.controller))
        if planner is None:
            raise InvalidInputError(f"{self.registry_name}: the arm plans its moves: add a planner section "
                                    "(planner: {plugin: ompl})")
        if state.phase == "pre_pick":
            return self._pre_pick(state, grasp.action, scene, planner)
        return self._pick(state, grasp.action, release, scene, planner)

    def _latency(self, measured: float) -> float:
        latency = self.settings.planning_latency
        return measured if latency == "measured" else float(latency)

    def _plan_and_go(self, robot: Robot, goal: Pose, scene: Scene, planner: Planner) -> PrimitiveResult:
        """Plan to ``goal`` (the belt runs for the planning latency), then follow the path."""
        plan = planner.plan(robot=robot, start=robot.joint_positions(), goal=goal)
        charged = scene.advance(self._latency(plan.planning_time))
        info = {"planning_time": plan.planning_time, "charged": charged}
        if not plan.solved or plan.path is None:
            failure = "plan_timeout" if plan.status is PlanStatus.TIMEOUT else f"plan_{plan.status.value}"
            return PrimitiveResult(success=False, failure=failure, message=plan.message, sim_time=charged, info=info)
        moved = robot.execute_path(plan.path)
        return PrimitiveResult(success=moved.success, failure=moved.failure, message=moved.message,
                               trajectory=moved.trajectory, sim_time=charged + moved.sim_time, info=info)

    def _pre_pick(self, state: ConveyorState, action: int, scene: Scene, planner: Planner) -> Execution:
        if action >= self.pre_pick_count:
            result = PrimitiveResult(success=False, failure="invalid_action",
                                     message=f"pre-pick action {action}: the task has {self.pre_pick_count}")
        else:
            result = self._plan_and_go(scene.robot, self.pre_pick_pose(action), scene, planner)
        controller: dict[str, Any] = ({"phase": "pick", "coordinate": action} if result.success
                                      else {"phase": "failed", "failure": result.failure})
        return Execution(results={"pre_pick": result}, sim_time=result.sim_time, controller=controller)

    def _pick(self, state: ConveyorState, action: int, release: ReleaseTarget, scene: Scene,
              planner: Planner) -> Execution:
        settings, robot = self.settings, scene.robot
        coordinate = state.controller.get("coordinate")
        results: dict[str, PrimitiveResult] = {}
        if action >= self.pick_count:
            results["pick"] = PrimitiveResult(success=False, failure="invalid_action",
                                              message=f"pick action {action}: the task has {self.pick_count}")
            return self._ended(results, "failed", coordinate)
        target = self.pick_pose(action)
        robot.open_gripper()
        move = robot.move_to(target, linear=True)
        elapsed = move.sim_time
        if not move.success:
            results["pick"] = move
            return self._ended(results, "failed", coordinate)
        now = state.time + elapsed
        estimates = state.estimates
        arrival = float(estimates["centre_time"]) + (settings.scene.pick_x - float(estimates["array_x"])) / max(
            float(estimates["speed"]), 1e-6)
        late = (now - arrival) * float(estimates["speed"])
        if arrival > now:
            elapsed += scene.advance(arrival - now)
        grip = robot.close_gripper()
        held = grip.attached
        if held is None:
            failure = "missed" if late > _LATE else "grasp_failed"
            results["pick"] = PrimitiveResult(success=False, failure=failure, sim_time=elapsed,
                                              message=f"{grip.message} ({late * 1000:+.0f} mm past the pick row "
                                                      "when the tool arrived)",
                                              info={"late_m": late})
            return self._ended(results, "failed", coordinate)
        results["pick"] = PrimitiveResult(success=True, sim_time=elapsed, info={"attached": held, "late_m": late})
        up = np.array([0.0, 0.0, settings.lift_height])
        lifted = Pose(position=np.asarray(robot.end_effector_pose().position, dtype=float) + up,
                      quaternion=target.quaternion)
        lift = robot.move_to(lifted, linear=True)
        place_at = (release.world if release.world is not None
                    else self.cell.bin_centre + np.array([0.0, 0.0, settings.place_height + 0.05]))
        carry = self._plan_and_go(robot, Pose.from_xyz_yaw(*(float(v) for v in place_at)), scene, planner) \
            if lift.success else lift
        robot.open_gripper()
        landed = scene.advance(settings.settle_time)
        position = self._object_position(scene, held)
        placed = carry.success and position is not None and self.cell.in_bin(position)
        results["place"] = PrimitiveResult(
            success=placed, failure=None if placed else (carry.failure if not carry.success else "dropped"),
            message="" if placed else carry.message or "the object is not in the bin",
            sim_time=lift.sim_time + carry.sim_time + landed, info=dict(carry.info))
        return self._ended(results, "placed" if placed else "grasped", coordinate)

    @staticmethod
    def _object_position(scene: Scene, name: str) -> np.ndarray | None:
        truth = scene.observe().ground_truth
        if truth is None or name not in truth.object_poses:
            return None
        return np.asarray(truth.object_poses[name].position, dtype=float)

    @staticmethod
    def _ended(results: dict[str, PrimitiveResult], outcome: str, coordinate: Any) -> Execution:
        failure = next((r.failure for r in results.values() if r.failure), None)
        controller: dict[str, Any] = {"phase": outcome, "coordinate": coordinate}
        if failure is not None:
            controller["failure"] = failure
        return Execution(results=results, sim_time=float(sum(r.sim_time for r in results.values())),
                         controller=controller)

    # ------------------------------------------------------------------ reward, metrics, success
    def _reward(self, *, state: State, action: int, next_state: State, results: Mapping[str, PrimitiveResult]) -> float:
        if not isinstance(state, ConveyorState) or not isinstance(next_state, ConveyorState):
            raise InvalidInputError(f"{self.registry_name}: rewards need ConveyorStates")
        outcome = next_state.phase
        value = {"placed": 1.0, "grasped": 0.5}.get(outcome, 0.0)
        if self.settings.reward == "negative_bonus":
            if outcome == "failed":
                value = -1.0
            if state.goal is not None and state.phase in ("pre_pick", "pick"):
                best = self.best_actions(state.goal, self._true_lateral(state))
                if action == best[0 if state.phase == "pre_pick" else 1]:
                    value += 1.0
        return value

    @staticmethod
    def _true_lateral(state: ConveyorState) -> float | None:
        truth, goal = state.ground_truth, state.goal
        if truth is None or goal is None or goal.shape not in truth.object_poses:
            return None
        return float(truth.object_poses[goal.shape].position[1])

    def metrics(self, *, state: State, next_state: State,
                results: Mapping[str, PrimitiveResult] | None = None) -> dict[str, float]:
        """The step's numbers.

        ``picked`` and ``placed`` (0/1 after a pick), ``planning_time`` (s, this step's planner calls),
        ``clock`` (simulated seconds since the reset when the step ended), and the perceived against
        the true classes of the state's object (:func:`perception_metrics`).
        """
        results = results or {}
        phase = next_state.phase if isinstance(next_state, ConveyorState) else ""
        planning = sum(float(r.info.get("planning_time", 0.0)) for r in results.values())
        metrics = {"picked": float(phase in ("placed", "grasped")), "placed": float(phase == "placed"),
                   "planning_time": planning,
                   "clock": float(next_state.time) if isinstance(next_state, ConveyorState) else 0.0}
        if isinstance(state, ConveyorState):
            metrics |= perception_metrics(state)
        return metrics

    def is_success(self, state: State) -> bool:
        """The object is in the bin."""
        return isinstance(state, ConveyorState) and state.phase == "placed"

    def is_terminal(self, state: State) -> bool:
        """Placed, grasped only, or failed: the object is gone either way."""
        return isinstance(state, ConveyorState) and state.terminal

    def progress(self, state: State) -> float:
        """1 placed, 0.5 grasped but not placed, 0 otherwise."""
        if not isinstance(state, ConveyorState):
            return 0.0
        return {"placed": 1.0, "grasped": 0.5}.get(state.phase, 0.0)

    def is_truncated(self, *, step: int) -> bool:
        """Two decisions make an episode; a third never comes."""
        return step >= 3

    # ------------------------------------------------------------------ reports
    def evaluation_extras(self, *, scenarios: Sequence[Scenario], reset: Callable[[Scenario], State],
                          seed: int) -> dict[str, Any]:
        """The proximity perception's confusion matrices on the evaluation scenarios (true x perceived class)."""
        del seed
        pairs: dict[str, list[tuple[int, int]]] = {"shape": [], "speed": [], "alignment": []}
        for scenario in scenarios:
            state = reset(scenario)
            if not isinstance(state, ConveyorState):
                continue
            for name, value in perception_metrics(state).items():
                if name.startswith("true_"):
                    kind = name.removeprefix("true_")
                    pairs[kind].append((int(value), int(perception_metrics(state)[f"perceived_{kind}"])))
        classes = {"shape": SHAPES, "speed": SPEEDS, "alignment": ALIGNMENTS}
        return {"perception": {kind: {"classes": list(classes[kind]), "confusion": confusion(found, classes[kind]),
                                      "accuracy": (sum(t == p for t, p in found) / len(found)) if found else None}
                               for kind, found in pairs.items()}}

    def published_results(self) -> list[PublishedResult]:
        """The paper's Table VII averages (Q-learning 93 %, SARSA 80 %)."""
        from .paper import PAPER_RESULTS

        return list(PAPER_RESULTS)

    def report_notes(self, summary: Mapping[str, Any]) -> list[str]:
        """The perception's accuracy and confusion matrices, and where the paper's tables are reproduced."""
        perception = summary.get("perception")
        lines = ["", "One episode is two decisions (pre-pick coordinate, then pick coordinate and grasp pose); "
                 "success = the object lies in the bin. The paper's Tables I-VII cell by cell: "
                 "`python -m manipipe.plugins.tasks.conveyor.protocol` (see the README)."]
        if not isinstance(perception, Mapping):
            return lines
        lines += ["", "#### Proximity perception against the ground truth (evaluation scenarios)", ""]
        for kind, entry in perception.items():
            classes = list(entry["classes"])
            accuracy = entry["accuracy"]
            lines += [f"{kind}: accuracy {'-' if accuracy is None else f'{100 * accuracy:.1f} %'}", "",
                      "| true \\ perceived | " + " | ".join(classes) + " | unknown |",
                      "| --- |" + " --- |" * (len(classes) + 1)]
            lines += [f"| {name} | " + " | ".join(str(v) for v in row) + " |"
                      for name, row in zip(classes, entry["confusion"], strict=True)]
            lines.append("")
        return lines




def perception_metrics(state: ConveyorState) -> dict[str, float]:
    """The perceived class indices of the state's object beside the true ones (3: unknown).

    ``perceived_<c>`` and ``true_<c>`` for ``c`` in shape, speed, alignment: what a confusion matrix counts.
    """
    values, goal = state.values, state.goal
    metrics: dict[str, float] = {}
    for position, (name, classes) in enumerate((("shape", SHAPES), ("speed", SPEEDS), ("alignment", ALIGNMENTS))):
        metrics[f"perceived_{name}"] = float(values[2 + position])
        if goal is not None:
            metrics[f"true_{name}"] = float(classes.index(getattr(goal, name)))
    return metrics


def confusion(pairs: list[tuple[int, int]], classes: tuple[str, ...]) -> list[list[int]]:
    """Counts ``[true][perceived]`` (the last column: unknown) of ``(true, perceived)`` index pairs."""
    table = [[0] * (len(classes) + 1) for _ in classes]
    for true, perceived in pairs:
        table[true][min(perceived, len(classes))] += 1
    return table


def random_test_case(case: int, objects: int, rng: np.random.Generator) -> list[ConveyorGoal]:
    """The paper's random test case ``case`` (Table VII) of ``objects`` objects, shuffled.

    1: a third of the objects per alignment (random shape and speed); 2: a third per speed;
    3 / 4 / 5: at least 40 % cuboids / spheres / cylinders, the rest random.
    """
    conditions: list[tuple[str, str, str]] = []
    for i in range(objects):
        shape, speed, alignment = (str(rng.choice(SHAPES)), str(rng.choice(SPEEDS)), str(rng.choice(ALIGNMENTS)))
        if case == 1:
            alignment = ALIGNMENTS[i * 3 // objects]
        elif case == 2:
            speed = SPEEDS[i * 3 // objects]
        elif case in (3, 4, 5) and i < math.ceil(0.4 * objects):
            shape = {3: "cuboid", 4: "sphere", 5: "cylinder"}[case]
        conditions.append((shape, speed, alignment))
    order = rng.permutation(objects)
    return [ConveyorGoal(name=f"case{case}-{n:03d}-{s}-{v}-{a}", shape=s, speed=v, alignment=a)
            for n, (s, v, a) in enumerate(conditions[i] for i in order)]
