"""The ``rope_reshape`` task: target shapes, pick-and-drop execution, the Eq. 3 reward and termination.

Paper Sec. V-D, V-F and VI. A decision is executed as a pick at the grasp point and, when the pick
caught the rope, a drop at the release point; the gripper then goes home (out of the camera's
view) and the rope is let come to rest before the next image.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from manipipe.core.camera import CameraModel
from manipipe.core.episode import EpisodeResult
from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces.planner import Planner
from manipipe.core.interfaces.primitive import MotionPrimitive
from manipipe.core.interfaces.simulator import Scene
from manipipe.core.interfaces.task import Task
from manipipe.core.scenes.description import SceneDescription
from manipipe.core.seeding import spawn_rng, spawn_seed
from manipipe.core.types import (
    CameraImage,
    Execution,
    Goal,
    GoalContext,
    GraspTarget,
    Observation,
    Pose,
    PrimitiveResult,
    PublishedResult,
    ReleaseTarget,
    Scenario,
    ShapeGoal,
    State,
)

from .config import RopeReshapeConfig
from .dlo.path import path_length, resample_path, scale_to_length, self_crossings
from .dlo.state import overlap_score, reshaping_reward
from .dlo.targets import load_target_file, target_library
from .paper import PAPER_DQN
from .scene import describe

if TYPE_CHECKING:
    from manipipe.core.testing.examples import ContractExamples

IMAGE_LENGTH_TOLERANCE = 0.25
"""A perceived target may be this much (relative) shorter or longer than the rope before it is refused."""

SETTLE_TIME = 2.0
"""Simulated seconds the rope may take to come to rest after a pick-and-drop."""


def camera_workspace(camera: CameraModel, *, plane_z: float) -> tuple[float, float, float, float]:
    """The axis-aligned table rectangle ``(x_min, x_max, y_min, y_max)`` inside the camera's view.

    The image corners are cast onto the plane ``z = plane_z``; the rectangle is the largest
    axis-aligned one inside their quadrilateral for a camera whose image axes follow world x and y
    (an overhead camera, possibly tilted), which is what the rope scenes use.
    """
    w, h = camera.width, camera.height
    corners = camera.pixel_to_plane(np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]), plane_z=plane_z)
    xs, ys = np.sort(corners[:, 0]), np.sort(corners[:, 1])
    return float(xs[1]), float(xs[2]), float(ys[1]), float(ys[2])


MAX_IMAGE_BYTES = 256 << 20
"""The largest target image file read (256 MiB)."""

_READABLE = "valid: PNG, JPEG or another format OpenCV reads"


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """File descriptor 2 sent to ``/dev/null`` for the block: image libraries (libjpeg, libpng) print there."""
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no descriptor 2 to silence
        yield
        return
    try:
        with Path(os.devnull).open("wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def read_target_image(path: str | Path, *, size: tuple[int, int] | None) -> np.ndarray:
    """The RGB pixels of the target image at ``path``, checked: a regular file, complete, decodable, not blank.

    Nothing is printed while it is decoded (libjpeg's and libpng's warnings about damaged files are
    silenced; a JPEG without its end marker is refused as truncated).

    Args:
        path: the image file.
        size: the camera's ``(width, height)`` the image must have; None: any.

    Raises:
        InvalidInputError: one line naming the file and what is wrong with it.
    """
    import cv2

    file = Path(path)
    if not file.is_file():
        raise InvalidInputError(f"{file}: no such target image (a regular file: PNG, JPEG or another format OpenCV "
                                "reads)")
    try:
        if file.stat().st_size > MAX_IMAGE_BYTES:
            raise InvalidInputError(f"{file}: the target image file is larger than {MAX_IMAGE_BYTES >> 20} MiB")
        data = file.read_bytes()
    except OSError as error:
        raise InvalidInputError(f"{file}: cannot read the target image ({error.strerror or error})") from None
    if data[:2] == b"\xff\xd8" and b"\xff\xd9" not in data[-64:]:
        raise InvalidInputError(f"{file}: the target image is a truncated or corrupt JPEG (no end marker); "
                                f"{_READABLE}")
    with _quiet_stderr():
        bgr = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR) if data else None
    if bgr is None:
        raise InvalidInputError(f"{file}: cannot read the target image ({_READABLE})")
    rgb = np.ascontiguousarray(bgr[:, :, ::-1]).astype(np.uint8, copy=False)
    if size is not None and (rgb.shape[1], rgb.shape[0]) != tuple(size):
        raise InvalidInputError(f"{file}: target image is {rgb.shape[1]}x{rgb.shape[0]} but the camera is "
                                f"{size[0]}x{size[1]}")
    if int(rgb.max()) == int(rgb.min()):
        raise InvalidInputError(f"{file}: the target image is blank (every pixel {tuple(int(c) for c in rgb[0, 0])}): "
                                "no rope can be seen in it; give an image of the rope in the target shape")
    return rgb


def goal_from_image(
    path: str | Path,
    *,
    perception: object,
    camera: CameraModel,
    table_height: float,
    cable_length: float,
    n_points: int,
    rng: np.random.Generator,
    keep_mask: bool = False,
) -> ShapeGoal:
    """A target from an image of the rope in the target shape, seen by ``camera``, through ``perception``.

    The perceived key points are cast onto the table plane, resampled to ``n_points`` and scaled
    about their first point to the rope's length (a skeleton is a little shorter than the rope).
    With ``keep_mask`` the perceived mask becomes the goal's mask (the target grid ``M*``).

    Raises:
        InvalidInputError: unreadable image, wrong size, no rope found, or a length far from the rope's.
    """
    from manipipe.core.interfaces.perception import Perception

    if not isinstance(perception, Perception):
        raise InvalidInputError(f"{path}: a target image needs a perception component (spec section 'perception')")
    file = Path(path)
    rgb = read_target_image(file, size=(camera.width, camera.height))
    perception.begin_episode()  # an image of its own: no earlier action's outcome holds for it
    percept = perception.perceive(
        Observation(images={"target": CameraImage(rgb=rgb, camera=camera)}, table_height=table_height), rng=rng
    )
    if not percept.found or percept.path is None:
        raise InvalidInputError(f"{file}: {percept.reason or 'no rope found in the target image'}")
    world = camera.pixel_to_plane(percept.path, plane_z=table_height)[:, :2]
    length = path_length(world)
    if abs(length - cable_length) > IMAGE_LENGTH_TOLERANCE * cable_length:
        raise InvalidInputError(
            f"{file}: the rope in the target image is {length:.3f} m long, the rope is {cable_length:.3f} m "
            f"(allowed: within {IMAGE_LENGTH_TOLERANCE:.0%})"
        )
    points = scale_to_length(resample_path(world, n_points), cable_length)
    mask = np.asarray(percept.mask, dtype=bool) if keep_mask and percept.mask is not None else None
    return ShapeGoal(name=file.stem, points=points, family="image", mask=mask)


class RopeReshapeTask(Task):
    """Bring the rope to a target shape; reward Eq. 3, success when rho exceeds the threshold.

    Goals are the built-in library (``library_size`` shapes of the rope's own length, placed inside
    the camera's view of the table) plus any target files and target images; with
    ``settle_targets`` each is collected from the simulated rope (:meth:`collect_goal`).
    """

    Config = RopeReshapeConfig
    config: RopeReshapeConfig
    required_primitives: ClassVar[tuple[str, ...]] = ("pick", "drop")
    progress_metric: ClassVar[str] = "rho"
    progress_label: ClassVar[str] = "overlap \u03c1"
    success_description: ClassVar[str] = "the overlap score exceeds the task's threshold"
    needs: ClassVar[frozenset[str]] = frozenset({"mask", "path"})
    needs_planner_when: ClassVar[tuple[tuple[str, object], ...]] = (("scene.robot", "arm"),)

    @classmethod
    def contract_examples(cls, rng: np.random.Generator) -> ContractExamples:
        """The rope examples the contract-test kit feeds this class (see :mod:`.contract_examples`)."""
        from .contract_examples import rope_contract_examples

        return rope_contract_examples(rng)

    @classmethod
    def contract_goal_context(cls) -> GoalContext:
        """The scene context the contract-test kit asks this task for goals in (see :mod:`.contract_examples`)."""
        from .contract_examples import rope_goal_context

        return rope_goal_context()

    def scene_description(self, *, seed: int) -> SceneDescription:
        """The rope on a table under the overhead camera (:func:`~.scene.describe`); clutter drawn from ``seed``."""
        return describe(self.config.scene, seed=seed)

    def _goals(self, *, context: GoalContext, rng: np.random.Generator) -> list[Goal]:
        cfg = self.config
        if context.cable_length is None:
            raise InvalidInputError(f"{self.registry_name}: the scene did not say how long the rope is")
        workspace = context.workspace
        if workspace is None:
            if context.camera is None:
                raise InvalidInputError(f"{self.registry_name}: need a workspace or a camera to place targets")
            workspace = camera_workspace(context.camera, plane_z=context.table_height)
        goals: list[Goal] = []
        if cfg.library_size:
            for shape in target_library(cable_length=context.cable_length, workspace=workspace,
                                        n_points=cfg.n_keypoints, rng=rng, count=cfg.library_size,
                                        margin=cfg.workspace_margin):
                goals.append(ShapeGoal(name=shape.name, points=shape.points, family=shape.family))
        for file in cfg.target_files:
            shape = load_target_file(file, cable_length=context.cable_length, n_points=cfg.n_keypoints)
            goals.append(ShapeGoal(name=shape.name, points=shape.points, family=shape.family))
        for image in cfg.target_images:
            if context.camera is None:
                raise InvalidInputError(f"{image}: a target image needs the scene's camera")
            goals.append(goal_from_image(image, perception=context.perception, camera=context.camera,
                                         table_height=context.table_height, cable_length=context.cable_length,
                                         n_points=cfg.n_keypoints, rng=rng,
                                         keep_mask=cfg.target_grid == "perceived"))
        if cfg.settle_targets and context.scene is not None:
            goals = [self.collect_goal(goal, scene=context.scene, perception=context.perception,
                                       seed=spawn_seed(context.seed, "settle", context.stream, index))
                     for index, goal in enumerate(goals)]
        return goals

    def collect_goal(self, goal: Goal, *, scene: Scene, perception: Any, seed: int) -> Goal:
        """``goal`` as the simulated rope holds it: laid out in that shape, settled, its vertices read back.

        With ``target_grid: perceived`` the goal also keeps the perceived mask of that image (the
        target grid ``M*`` is then what the camera sees of a rope in the target). A goal that is not
        a :class:`ShapeGoal`, or one the scene cannot lay the rope out in, is returned as it is.
        """
        from manipipe.core.errors import InputError
        from manipipe.core.interfaces.perception import Perception

        if not isinstance(goal, ShapeGoal):
            return goal
        if isinstance(perception, Perception):  # a new layout: nothing an earlier action taught holds for it
            perception.begin_episode()
        try:
            observation = scene.reset(seed=seed, scenario=Scenario(name=f"target-{goal.name}", goal=goal,
                                                                    initial=goal, seed=seed))
        except InputError:  # a shape this scene cannot lay out (e.g. too few segments for it): keep it as drawn
            return goal
        truth = observation.ground_truth
        if truth is None or truth.cable_vertices is None:
            return goal
        points = resample_path(np.asarray(truth.cable_vertices, dtype=np.float64)[:, : goal.points.shape[1]],
                               len(goal.points))
        mask = None
        if self.config.target_grid == "perceived" and observation.images and perception is not None:
            percept = perception.perceive(observation, rng=spawn_rng(seed, "target-perception"))
            if percept.found and percept.mask is not None:
                mask = np.asarray(percept.mask, dtype=bool)
        true_mask = None if truth.cable_mask is None else np.asarray(truth.cable_mask, dtype=bool)
        return ShapeGoal(name=goal.name, points=points, family=goal.family, mask=mask, true_mask=true_mask)

    def _execute(self, *, state: State, grasp: GraspTarget, release: ReleaseTarget, scene: Scene,
                 primitives: Mapping[str, MotionPrimitive], planner: Planner | None) -> Execution:
        """Pick at the grasp point, drop at the release point if the pick held the rope; go home; let it settle."""
        robot = scene.robot
        results: dict[str, PrimitiveResult] = {}
        fault: str | None = None
        sim_time = 0.0
        if grasp.world is not None:
            pick = primitives["pick"].execute(robot=robot, target=_table_pose(grasp.world, grasp.angle),
                                              planner=planner)
            results["pick"] = pick
            sim_time += pick.sim_time
            if pick.failure == "simulator_fault":
                fault = pick.message or "simulator fault during pick"
            elif pick.success and release.world is not None:
                drop = primitives["drop"].execute(
                    robot=robot, target=_table_pose(release.world, grasp.angle + release.rotation), planner=planner)
                results["drop"] = drop
                sim_time += drop.sim_time
                if drop.failure == "simulator_fault":
                    fault = drop.message or "simulator fault during drop"
        robot.open_gripper()
        if fault is None:
            home = robot.go_home()
            sim_time += home.sim_time
            sim_time += scene.settle(max_time=SETTLE_TIME)
        return Execution(results=results, sim_time=sim_time, fault=fault)

    def _reward(self, *, state: State, action: int, next_state: State,
                results: Mapping[str, PrimitiveResult]) -> float:
        cols = state.values.shape[1]
        cell = (action // cols, action % cols)
        return reshaping_reward(state.values, cell, next_state.values, k=self.config.reward_gain)

    def metrics(self, *, state: State, next_state: State,
                results: Mapping[str, PrimitiveResult] | None = None) -> dict[str, float]:
        """The overlap score before and after the step (``rho_before``, ``rho_after``)."""
        return {"rho_before": float(overlap_score(state.values)), "rho_after": float(overlap_score(next_state.values))}

    def progress(self, state: State) -> float:
        """The overlap score rho of ``state`` (of its true grids with ``success_on: ground_truth``)."""
        return float(overlap_score(self._scored_values(state)))

    def is_success(self, state: State) -> bool:
        """Whether the overlap score exceeds the success threshold (``success_on`` says which score)."""
        return overlap_score(self._scored_values(state)) > self.config.success_threshold

    def _scored_values(self, state: State) -> np.ndarray:
        """The grid success is scored on: the perceived ``values``, or the simulator's (``success_on``)."""
        if self.config.success_on == "perceived":
            return state.values
        true_values = getattr(state, "true_values", None)
        if true_values is None:
            raise InvalidInputError(f"{self.registry_name}: success_on: ground_truth needs the simulator's rope mask "
                                    "and collected targets (settle_targets: true with a simulator)")
        return np.asarray(true_values)

    def is_truncated(self, *, step: int) -> bool:
        """Whether ``max_steps`` steps have been taken."""
        return step >= self.config.max_steps

    def diagnose_failure(self, failure: str | None, *, scene: Scene, goal: Goal) -> str | None:
        """A rope left lying across itself (and not in a target that does) counts as ``tangled``."""
        if failure != "max_steps":
            return failure
        truth = scene.observe().ground_truth
        goal_points = getattr(goal, "points", None)
        if (truth is not None and truth.cable_vertices is not None and goal_points is not None
                and self_crossings(truth.cable_vertices[:, :2]) > self_crossings(goal_points)):
            return "tangled"
        return failure

    def evaluation_extras(self, *, scenarios: Sequence[Scenario], reset: Callable[[Scenario], State],
                          seed: int) -> dict[str, Any]:
        """``target_in_place``: each scenario's target scored with the rope laid out along it and settled.

        The score is the one success is judged on (``success_on``). Where that grid's target is
        drawn (no collected mask) this bounds what any policy can reach: a scenario whose in-place
        score is not above the success threshold cannot be solved, because the settled rope's grid
        cells never all match the drawn target's. A collected target (its perceived mask, or with
        ``success_on: ground_truth`` its simulator mask, whatever ``target_grid`` says) is itself a
        configuration the rope held, so every scenario is solvable; re-laying the rope along its
        path moves it by millimetres as it settles again, and the score says how sensitive the
        threshold is to that.
        """
        scores = []
        for index, scenario in enumerate(scenarios):
            placed = Scenario(name=f"{scenario.name}-in-place", goal=scenario.goal, initial=scenario.goal,
                              seed=spawn_seed(seed, "in-place", index))
            scores.append(float(overlap_score(self._scored_values(reset(placed)))))
        threshold = float(self.config.success_threshold)
        solvable = sum(r > threshold for r in scores)
        target_mask = "mask" if self.config.success_on == "perceived" else "true_mask"
        collected = all(getattr(s.goal, target_mask, None) is not None for s in scenarios)
        return {"target_in_place": {"rho": [round(r, 4) for r in scores], "threshold": threshold,
                                    "solvable": solvable, "collected": collected}}

    def published_results(self) -> list[PublishedResult]:
        """The paper's DQN: 76.7 % within 12 steps, 86.7 % within 18, from 500 transitions."""
        return [PAPER_DQN]

    def report_notes(self, summary: Mapping[str, Any]) -> list[str]:
        """What the rope laid out along each target scores (``target_in_place``): how solvable the scenarios are."""
        if "target_in_place" not in summary:
            return []
        tip = summary["target_in_place"]
        relaid = (f"a rope laid out along each scenario's target path and let settle scores rho > "
                  f"{tip['threshold']} in {tip['solvable']}/{len(tip['rho'])} scenarios (mean rho "
                  f"{sum(tip['rho']) / max(1, len(tip['rho'])):.3f})")
        if tip.get("collected"):
            seen = ", seen through the pipeline's perception" if self.config.target_grid == "perceived" else ""
            return [f"Every target was collected from the simulated rope (a configuration it held{seen}), so every "
                    f"scenario is solvable. As a measure of how sensitive the threshold is to millimetres of "
                    f"settling: {relaid}.", ""]
        return [f"Reachable at best: {relaid}; no policy can solve more.", ""]

    def success_ceiling(self, summary: Mapping[str, Any]) -> tuple[float, str] | None:
        """With drawn targets, the share of scenarios a rope laid out in the target solves (collected: none)."""
        tip = summary.get("target_in_place")
        if not tip or tip.get("collected"):
            return None
        return tip["solvable"] / max(1, len(tip["rho"])), "rope laid in the target (ceiling)"

    def episode_figures(self, episode: EpisodeResult, *, directory: Path, policy: str) -> list[Path]:
        """The episode's Fig. 4-style montage (with the Q-value map when the policy has one) and Fig. 7-8 sequence."""
        from .figures import binarized_sequence, episode_montage

        outcome = f"solved in {episode.steps_to_success} steps" if episode.success else \
            f"not solved ({episode.failure}), rho={episode.final_progress:.2f}"
        name = episode.scenario.name
        montage = episode_montage(episode.frames, directory / f"{name}_{policy}.png",
                                  title=f"{policy} on {name} (target {episode.scenario.goal.name}): {outcome}")
        sequence = binarized_sequence(episode.frames, directory / f"{name}_{policy}_sequence.png",
                                      title=f"{policy}, {name}: {outcome}")
        return [montage, sequence]


def _table_pose(point: np.ndarray, yaw: float) -> Pose:
    return Pose.from_xyz_yaw(float(point[0]), float(point[1]), float(point[2]), yaw=yaw)
