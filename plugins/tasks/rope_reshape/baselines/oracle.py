"""The ``oracle`` demonstrator: the grasp whose predicted pick-and-drop scores best, else the farthest point.

Simulated lookahead (``model="simulator"``, default, when the pipeline lends the policy its
simulator as a :class:`~manipipe.core.interfaces.model.TransitionModel`): every graspable cell
(s in {2, 3}; with ``candidates`` only that many, the best by the drag model below) is executed
from the current state in the pipeline's own simulator and rolled back, and scored by its real
outcome::

    value = rho(next state) + 1 [success] + shape_weight * (e_now - e_next) / e_now

The best value wins (ties: the lower cell index). When no cell raises rho (a plateau), the
``plateau_branches`` best first moves are each followed by every second move, and the first move
of the best pair is taken. Every simulated step is kept in ``planned`` (for
``train.learn_from_plans``). Without a lent model the drag-model lookahead below decides.

Farthest-point rule (the demonstrator of the paper's Sec. V-F, made greedy and repeatable):

1. Pair every rope point with its target point by the paper's projection (Sec. V-C): point ``k`` of
   ``n`` goes to target point ``s = projection_index(k, n=n, m=m)`` of the target path oriented
   like the rope (``orient_like``: its first point is the target end closest to the rope's first).
   With equal counts this pairs point ``k`` with target point ``k``.
2. Measure each point's displacement to its paired target point.
3. Grasp the grid cell of the point with the largest displacement (the first in rope order on a
   tie) among the points whose cell the state shows the rope in (s in {2, 3}; any point when none
   is). Moving that point to its target is what the pipeline's projection release then does.

The points are, with ``source="ground_truth"`` (default), the simulator's rope vertices
(``state.ground_truth.cable_vertices``) against ``state.target_world``, compared on the table plane
(x, y, metres) and mapped to cells with ``state.camera.project`` and ``cell_of_pixel``; vertices
projecting outside the image are skipped. With ``source="perception"``, or when the state lacks
ground truth, ``target_world`` or a camera, they are the current key-point path against the target
path, in pixels. Without a current path either, the ``random_free_point`` rule applies.

Lookahead (``lookahead=True``, default, ground truth only; it runs before the rule above, which is
the fallback): every graspable cell (s in {2, 3}) is tried on a model of the pipeline's
pick-and-drop. The grasp is taken as the pipeline computes it: the cell's key point
(``key_point_in_cell`` of the current path) mapped to the table (``camera.pixel_to_plane``), the
simulator vertex nearest to it (cells with no vertex within ``reach_m`` would be void grasps and
are skipped), and the release is the grasped key point's projection (``projection_index``) on the
target, read from ``target_world`` as the projection release does. The rope after the move is
predicted with :func:`~manipipe.plugins.tasks.rope_reshape.dlo.drag.stiff_drag` (follow-the-leader with the displacement
spread over ``bend`` points, for the rod's bending stiffness; one prediction per entry of
``bends``), drawn into the image with the rope's apparent width, reduced to a grid with the
representation's threshold and scored::

    score = mean over bends of [ rho(predicted grid, M*)
                                 + shape_weight * (e_now - e_pred) / e_now
                                 - tangle_penalty * (crossings(predicted) > crossings(target)) ]

where ``e`` is the mean vertex-to-projected-target distance (:func:`displacements`). The best
score wins (ties: the longer move); when no cell scores above the current rho the farthest-point
rule above decides.

A point within the tolerance (``tolerance_m`` / ``tolerance_px``) of its target counts as placed;
when every point is placed the rope already matches the target, and the oracle still grasps the
farthest point (a valid action is always returned); :meth:`OraclePolicy.decide` reports this as
``settled``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Literal, cast

import numpy as np
from numpy.typing import NDArray

from manipipe.core.config import ComponentConfig
from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces.model import Prediction
from manipipe.core.interfaces.policy import GraspPolicy
from manipipe.core.types import State

from ..config import OracleConfig
from ..dlo.drag import stiff_drag
from ..dlo.grid import key_point_in_cell
from ..dlo.path import orient_like, self_crossings
from ..dlo.raster import coarse_grid, rope_width_px
from ..dlo.release import projection_index
from ..dlo.state import combine_state, overlap_score
from ..state import RopeState
from .path_order import image_size_of, pixel_actions, pixel_points
from .random_free_point import free_point_action, grid_values

if TYPE_CHECKING:
    from manipipe.core.testing.examples import ContractExamples

__all__ = ["OracleDecision", "OraclePolicy", "displacements"]


FloatArray = NDArray[np.float64]


def _shape_error(state: RopeState) -> float | None:
    """Mean distance (m) of the simulator's rope vertices to their projected target points (None without them)."""
    truth, target = state.ground_truth, state.target_world
    if truth is None or truth.cable_vertices is None or target is None or len(truth.cable_vertices) == 0:
        return None
    vertices = np.asarray(truth.cable_vertices, dtype=np.float64)[:, :2]
    return float(np.mean(displacements(vertices, np.asarray(target, dtype=np.float64)[:, :2])))


@dataclass(frozen=True)
class OracleDecision:
    """What the oracle chose and why.

    Attributes:
        action: the row-major grasp cell.
        source: ``simulator`` (the best simulated outcome), ``ground_truth`` (rope vertices, metres),
            ``perception`` (key points, pixels) or ``free_point`` (no rope points to compare: the
            random_free_point rule).
        index: the chosen rope point's index in rope order (None for ``free_point``).
        distance: its displacement to its projected target point (metres or pixels).
        settled: whether every compared point was within the tolerance of its target.
        value: for ``simulator``, the best single move's simulated value (rho, +1 for a success, plus
            the shape term).
    """

    action: int
    source: Literal["simulator", "ground_truth", "perception", "free_point"]
    index: int | None = None
    distance: float | None = None
    settled: bool = False
    value: float | None = None


def displacements(current: FloatArray, target: FloatArray) -> FloatArray:
    """Distance of each current point to its projected target point (target oriented like ``current``).

    Args:
        current: ``(n, 2)`` points in rope order, ``n >= 1``.
        target: ``(m, 2)`` target points, ``m >= 1``.
    """
    if len(current) >= 2 and len(target) >= 2:
        target = orient_like(target, current)
    n, m = len(current), len(target)
    paired = target[[projection_index(k, n=n, m=m) for k in range(n)]]
    return cast(FloatArray, np.linalg.norm(current - paired, axis=1))


class OraclePolicy(GraspPolicy):
    """Greedy demonstrator: grasps the cell of the rope point farthest from its projected target point.

    See the module docstring for the full rule. It never explores (``explore`` is ignored) and
    uses ``rng`` only in the ``random_free_point`` fallback.
    """

    Config: ClassVar[type[ComponentConfig]] = OracleConfig
    learns: ClassVar[bool] = False
    uses_model: ClassVar[bool] = True

    @classmethod
    def contract_examples(cls, rng: np.random.Generator) -> ContractExamples:
        """The rope examples the contract-test kit feeds this class (see :mod:`..contract_examples`)."""
        from ..contract_examples import rope_contract_examples

        return rope_contract_examples(rng)

    @property
    def settings(self) -> OracleConfig:
        """The validated config."""
        return cast(OracleConfig, self.config)

    def decide(self, state: State, *, rng: np.random.Generator) -> OracleDecision:
        """The oracle's choice in ``state`` with its reason (``act`` returns its ``action``); fills ``planned``."""
        self.planned = []
        owner = self.registry_name
        values = grid_values(state, self.action_space, owner=owner)
        if isinstance(state, RopeState):
            if self.settings.source == "ground_truth" and self.settings.lookahead:
                decision = self._simulated(state, values)
                if decision is not None:
                    return decision
                decision = self._lookahead(state, values)
                if decision is not None:
                    return decision
            if self.settings.source == "ground_truth":
                decision = self._ground_truth(state, values)
                if decision is not None:
                    return decision
            decision = self._perception(state, values)
            if decision is not None:
                return decision
        return OracleDecision(action=free_point_action(values, rng), source="free_point")

    def _act(self, state: State, *, rng: np.random.Generator, explore: bool) -> int:
        return self.decide(state, rng=rng).action

    def _ground_truth(self, state: RopeState, values: NDArray[np.integer]) -> OracleDecision | None:
        truth = state.ground_truth
        camera = state.camera
        if truth is None or truth.cable_vertices is None or state.target_world is None or camera is None:
            return None
        owner = self.registry_name
        vertices = np.asarray(truth.cable_vertices, dtype=np.float64)
        target = np.asarray(state.target_world, dtype=np.float64)
        if vertices.ndim != 2 or vertices.shape[1] != 3 or not np.all(np.isfinite(vertices)):
            raise InvalidInputError(
                f"{owner}: ground_truth.cable_vertices must be an (N, 3) finite array, "
                f"got shape {vertices.shape}"
            )
        if target.ndim != 2 or target.shape[1] not in (2, 3) or not np.all(np.isfinite(target)):
            raise InvalidInputError(
                f"{owner}: target_world must be an (M, 2) or (M, 3) finite array, got shape {target.shape}"
            )
        if len(vertices) == 0 or len(target) == 0:
            return None
        distance = displacements(vertices[:, :2], target[:, :2])
        pixels = camera.project(vertices)
        inside = (
            (pixels[:, 0] >= 0.0) & (pixels[:, 0] < camera.width)
            & (pixels[:, 1] >= 0.0) & (pixels[:, 1] < camera.height)
        )
        if not inside.any():
            return None
        return self._pick(
            pixels, distance, inside, values, height=camera.height, width=camera.width,
            tolerance=self.settings.tolerance_m, source="ground_truth",
        )

    def _lookahead(self, state: RopeState, values: NDArray[np.integer]) -> OracleDecision | None:
        """The graspable cell whose pick-and-drop the drag model predicts to score best (see the module docstring)."""
        scores = self._drag_scores(state, values)
        if not scores:
            return None
        action, (score, shift, grasped) = max(scores.items(), key=lambda item: (item[1][0], item[1][1]))
        if score <= overlap_score(values):
            return None
        return OracleDecision(action=action, source="ground_truth", index=grasped, distance=shift)

    def _drag_scores(self, state: RopeState, values: NDArray[np.integer]) -> dict[int, tuple[float, float, int]]:
        """Every reachable graspable cell's drag-model score, move length and grasped vertex (empty without data)."""
        truth, camera, path, target = state.ground_truth, state.camera, state.current_path, state.target_world
        if (truth is None or truth.cable_vertices is None or camera is None or path is None or target is None
                or len(path) < 2 or len(truth.cable_vertices) < 2 or len(target) < 2):
            return {}
        cfg = self.settings
        rows, cols = values.shape
        vertices = np.asarray(truth.cable_vertices, dtype=np.float64)
        flat = vertices[:, :2]
        target_xy = np.asarray(target, dtype=np.float64)[:, :2]
        segment = float(np.mean(np.linalg.norm(np.diff(flat, axis=0), axis=1)))
        thickness = rope_width_px(state.current_mask, state.current_path)
        error_now = float(np.mean(displacements(flat, target_xy)))
        target_crossings = self_crossings(target_xy)
        scores: dict[int, tuple[float, float, int]] = {}
        for action in np.flatnonzero(values.reshape(-1) >= 2):
            i, j = divmod(int(action), cols)
            k = key_point_in_cell(path, i, j, height=camera.height, width=camera.width, rows=rows, cols=cols)
            fingers = camera.pixel_to_plane(path[k][None, :], plane_z=state.table_height)[0, :2]
            gaps = np.linalg.norm(flat - fingers, axis=1)
            grasped = int(np.argmin(gaps))
            if gaps[grasped] > cfg.reach_m:
                continue  # the gripper would close on nothing
            s = projection_index(k, n=len(path), m=len(state.target_path))
            if len(target_xy) == len(state.target_path):
                release = target_xy[s]
            else:
                release = camera.pixel_to_plane(state.target_path[s][None, :], plane_z=state.table_height)[0, :2]
            score = 0.0
            for bend in cfg.bends:
                moved = stiff_drag(flat, grasped, release, segment=segment, bend=bend)
                pixels = camera.project(np.column_stack([moved, vertices[:, 2]]))
                grid = coarse_grid(pixels, width=camera.width, height=camera.height, thickness_px=thickness,
                                   rows=rows, cols=cols, threshold=cfg.grid_threshold)
                value = overlap_score(combine_state(grid, state.target_grid))
                if error_now > 0.0:
                    error = float(np.mean(displacements(moved, target_xy)))
                    value += cfg.shape_weight * (error_now - error) / error_now
                if self_crossings(moved) > target_crossings:
                    value -= cfg.tangle_penalty
                score += value / len(cfg.bends)
            scores[int(action)] = (score, float(np.linalg.norm(release - flat[grasped])), grasped)
        return scores

    def _simulated(self, state: RopeState, values: NDArray[np.integer]) -> OracleDecision | None:
        """The graspable cell whose simulated pick-and-drop scores best (None without a lent simulator)."""
        cfg, model = self.settings, self.model
        if cfg.model != "simulator" or model is None or not model.available:
            return None
        cells = [int(a) for a in np.flatnonzero(values.reshape(-1) >= 2)]
        if not cells:
            return None
        if cfg.candidates and len(cells) > cfg.candidates:
            drag = self._drag_scores(state, values)
            cells = sorted(cells, key=lambda a: (-drag[a][0], a) if a in drag else (np.inf, a))[: cfg.candidates]
        error_now = _shape_error(state)
        outcomes: list[tuple[float, int]] = []
        for action in cells:
            prediction = model.predict(state, action)
            self.planned.append((state, action, prediction))
            if not prediction.failed:
                outcomes.append((self._outcome_value(prediction, error_now), action))
        if not outcomes:
            return None
        outcomes.sort(key=lambda item: (-item[0], item[1]))
        best_value, best_action = outcomes[0]
        if best_value <= overlap_score(values) and cfg.plateau_branches:
            best_pair = best_value
            for _, first in outcomes[: cfg.plateau_branches]:
                with model.branch(state, first) as step:
                    after = step.next_state
                    if step.failed or not isinstance(after, RopeState):
                        continue
                    for second in np.flatnonzero(after.values.reshape(-1) >= 2):
                        prediction = model.predict(after, int(second))
                        self.planned.append((after, int(second), prediction))
                        value = -np.inf if prediction.failed else self._outcome_value(prediction, error_now)
                        if value > best_pair:
                            best_pair, best_action = value, first
        return OracleDecision(action=best_action, source="simulator", value=best_value)

    def _outcome_value(self, prediction: Prediction, error_now: float | None) -> float:
        """A simulated outcome's score: its overlap, +1 for a success, plus the shape term."""
        value = float(prediction.metrics.get("rho_after", 0.0)) + (1.0 if prediction.terminated else 0.0)
        after = prediction.next_state
        if self.settings.shape_weight and error_now and isinstance(after, RopeState):
            error = _shape_error(after)
            if error is not None:
                value += self.settings.shape_weight * (error_now - error) / error_now
        return value

    def _perception(self, state: RopeState, values: NDArray[np.integer]) -> OracleDecision | None:
        if state.current_path is None or len(state.current_path) == 0 or len(state.target_path) == 0:
            return None
        owner = self.registry_name
        current = pixel_points("current_path", state.current_path, owner=owner)
        target = pixel_points("target_path", state.target_path, owner=owner)
        height, width = image_size_of(state, self.settings.image_size, owner=owner)
        distance = displacements(current, target)
        inside = np.ones(len(current), dtype=bool)
        return self._pick(
            current, distance, inside, values, height=height, width=width,
            tolerance=self.settings.tolerance_px, source="perception",
        )

    def _pick(
        self,
        pixels: FloatArray,
        distance: FloatArray,
        inside: NDArray[np.bool_],
        values: NDArray[np.integer],
        *,
        height: int,
        width: int,
        tolerance: float,
        source: Literal["ground_truth", "perception"],
    ) -> OracleDecision:
        actions = pixel_actions(pixels, height=height, width=width, space=self.action_space)
        # Only cells the state shows the rope in (s in {2, 3}) can be grasped; a point whose cell the
        # grid misses (a rope end barely entering it) would be a void grasp, so it is passed over.
        graspable = inside & (values.reshape(-1)[actions] >= 2)
        ranked = np.where(graspable if graspable.any() else inside, distance, -np.inf)
        index = int(np.argmax(ranked))
        return OracleDecision(
            action=int(actions[index]),
            source=source,
            index=index,
            distance=float(distance[index]),
            settled=bool(np.all(distance[inside] <= tolerance)),
        )
