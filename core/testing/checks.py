"""Contract checks: one function per property per role.

Each check takes a built component and raises :class:`ContractViolationError` saying what is wrong and
what to fix. :data:`CHECKS` lists the checks of each role; the common ones apply to every role.
"""

from __future__ import annotations

import inspect
import itertools
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from manipipe.plugins.tasks.rope_reshape.state import RopeState

from ..config import ComponentConfig
from ..errors import InputError, InvalidInputError
from ..interfaces import (
    ROLES,
    Component,
    GraspPolicy,
    Perception,
    ReleaseRule,
    ShapeRepresentation,
    Task,
)
from ..spaces import DiscreteSpace, IntegerBoxSpace
from ..types import GoalContext, GraspTarget, Observation, Percept, State
from .examples import ContractExamples, default_examples, example_camera, example_transitions

Check = Callable[[Component], None]


class ContractViolationError(AssertionError):
    """A component breaks its role's contract; the message says how to fix it."""


def _fail(component: Component, message: str) -> None:
    raise ContractViolationError(f"{type(component).__name__}: {message}")


def _expect_input_error(component: Component, what: str, call: Callable[[], object]) -> None:
    """Fail unless ``call()`` raises an :class:`InputError` (``what`` names the bad input in the message)."""
    try:
        call()
    except InputError:
        return
    _fail(component, f"{what} did not raise an InputError")


def fresh(component: Component) -> Component:
    """A new instance of ``component``'s class with the same config and constructor keywords."""
    cls = type(component)
    params = inspect.signature(cls.__init__).parameters
    kwargs = {name: getattr(component, name) for name, p in params.items()
              if p.kind is inspect.Parameter.KEYWORD_ONLY and hasattr(component, name)}
    clone = cls(component.config, **kwargs)
    clone.registry_name = component.registry_name
    return clone


def examples_for(component: Component, seed: int = 0) -> ContractExamples:
    """The inputs checks feed ``component``: its own ``contract_examples(rng)`` or the kit's rope examples."""
    rng = np.random.default_rng(seed)
    own = getattr(type(component), "contract_examples", None)
    if callable(own):
        examples: object = own(rng)
        if not isinstance(examples, ContractExamples):
            raise ContractViolationError(f"{type(component).__name__}: contract_examples(rng) must return a "
                                  "manipipe.core.testing.ContractExamples")
        return examples
    rows, cols = 10, 16
    space = getattr(component, "action_space", None)
    if isinstance(space, DiscreteSpace) and space.shape is not None and len(space.shape) == 2:
        rows, cols = space.shape
    return default_examples(rng, rows=rows, cols=cols)


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


# ---------------------------------------------------------------- common
def check_role_base_class(component: Component) -> None:
    """The component derives from its role's base class and names a known role."""
    if component.role not in ROLES:
        _fail(component, f"role {component.role!r} is not one of {', '.join(ROLES)}; derive from a role's ABC")
    if not isinstance(component, ROLES[component.role]):
        _fail(component, f"must subclass {ROLES[component.role].__name__}")


def check_has_docstring(component: Component) -> None:
    """The class has a docstring saying what it does (shown in ``manipipe plugins`` and docs)."""
    if not (type(component).__doc__ or "").strip():
        _fail(component, "add a class docstring (Google style: one summary line, then details)")


def check_config_defaults_valid(component: Component) -> None:
    """``Config`` is a ComponentConfig whose defaults validate, and the component holds one."""
    cfg_cls = type(component).Config
    if not (inspect.isclass(cfg_cls) and issubclass(cfg_cls, ComponentConfig)):
        _fail(component, "Config must subclass manipipe.core.config.ComponentConfig")
    if not isinstance(component.config, cfg_cls):
        _fail(component, f"self.config must be a {cfg_cls.__name__}, got {type(component.config).__name__}")
    try:
        cfg_cls()
    except ValidationError as error:
        _fail(component, f"Config() must be valid with its defaults (give every field a default): {error}")


def check_config_rejects_unknown_keys(component: Component) -> None:
    """An unknown param is an error, not silently ignored (``extra="forbid"``)."""
    data = component.config.model_dump()
    data["__not_a_param__"] = 1
    try:
        type(component).Config.model_validate(data)
    except ValidationError:
        return
    _fail(component, "Config accepted an unknown key; inherit from ComponentConfig (extra='forbid')")


def check_config_round_trip(component: Component) -> None:
    """The config survives a JSON dump and reload (specs and run directories store it as JSON/YAML)."""
    cfg = component.config
    again = type(component).Config.model_validate(cfg.model_dump(mode="json"))
    if again != cfg:
        _fail(component, f"Config does not round-trip through JSON: {cfg!r} != {again!r}")


def check_config_immutable(component: Component) -> None:
    """A built component's config cannot be changed behind its back."""
    cfg = component.config
    name = next(iter(type(cfg).model_fields), None)
    if name is None:
        return
    try:
        setattr(cfg, name, getattr(cfg, name))
    except (ValidationError, TypeError, AttributeError):
        return
    _fail(component, "Config must be frozen (ComponentConfig sets frozen=True)")


def check_close_idempotent(component: Component) -> None:
    """``close()`` may be called twice; ``closed`` turns True."""
    clone = fresh(component)
    clone.close()
    clone.close()
    if not clone.closed:
        _fail(component, "after close(), .closed must be True (call super().close() or override _close only)")


COMMON_CHECKS: tuple[Check, ...] = (
    check_role_base_class,
    check_has_docstring,
    check_config_defaults_valid,
    check_config_rejects_unknown_keys,
    check_config_round_trip,
    check_config_immutable,
    check_close_idempotent,
)


# ---------------------------------------------------------------- perception
def _same_percept(a: Percept, b: Percept) -> bool:
    def same(x: Any, y: Any) -> bool:
        if x is None or y is None:
            return x is y
        return bool(np.array_equal(x, y))

    return a.found == b.found and same(a.mask, b.mask) and same(a.path, b.path) and dict(a.features) == dict(b.features)


def check_perception_finds_object(component: Component) -> None:
    """On the example scene the percept is found, with a mask of the image's size and a path inside it."""
    assert isinstance(component, Perception)
    ex = examples_for(component)
    if ex.observation is None:
        return
    percept = component.perceive(ex.observation, rng=_rng())
    if not isinstance(percept, Percept):
        _fail(component, f"perceive() must return a Percept, got {type(percept).__name__}")
    if not percept.found:
        _fail(component, f"found nothing in the example scene ({percept.reason})")
    if component.needs_image:
        h, w = ex.observation.image().rgb.shape[:2]
        if percept.mask is None or percept.mask.shape != (h, w) or percept.mask.dtype != np.bool_:
            _fail(component, f"the mask must be a bool array of shape {(h, w)}")
        if percept.path is None or percept.path.ndim != 2 or len(percept.path) < 2:
            _fail(component, "the path must be an (n >= 2, 2) array of ordered key points")
        assert percept.path is not None
        if not (np.all(np.isfinite(percept.path)) and np.all(percept.path >= -0.5)
                and np.all(percept.path[:, 0] <= w + 0.5) and np.all(percept.path[:, 1] <= h + 0.5)):
            _fail(component, "path key points must be finite pixel coordinates (u, v) inside the image")


def check_perception_deterministic(component: Component) -> None:
    """The same observation and seed give the same percept."""
    assert isinstance(component, Perception)
    ex = examples_for(component)
    if ex.observation is None:
        return
    a = component.perceive(ex.observation, rng=_rng(7))
    b = fresh(component).perceive(ex.observation, rng=_rng(7))  # type: ignore[attr-defined]
    if not _same_percept(a, b):
        _fail(component, "two runs with the same seed gave different percepts; use only the rng passed in")


def check_perception_leaves_input_untouched(component: Component) -> None:
    """Perceiving does not modify the observation's image."""
    assert isinstance(component, Perception)
    ex = examples_for(component)
    if ex.observation is None or not component.needs_image:
        return
    before = ex.observation.image().rgb.copy()
    component.perceive(ex.observation, rng=_rng())
    if not np.array_equal(before, ex.observation.image().rgb):
        _fail(component, "perceive() modified the input image in place; work on a copy")


def check_perception_reports_nothing_found(component: Component) -> None:
    """An empty scene gives ``found=False`` with a reason, never an exception."""
    assert isinstance(component, Perception)
    ex = examples_for(component)
    if ex.blank_observation is None:
        return
    try:
        percept = component.perceive(ex.blank_observation, rng=_rng())
    except Exception as error:
        _fail(component, f"an empty scene raised {type(error).__name__}: {error}; return Percept(found=False, "
              "reason=...) instead")
        return
    if percept.found or not percept.reason:
        _fail(component, "an empty scene must give Percept(found=False) with a non-empty reason")


def check_perception_rejects_bad_image(component: Component) -> None:
    """A malformed image (float, grayscale) is an InvalidInputError with a clear message."""
    assert isinstance(component, Perception)
    ex = examples_for(component)
    if ex.observation is None or not component.needs_image:
        return
    frame = ex.observation.image()
    for bad in (frame.rgb.astype(np.float32), frame.rgb[:, :, 0]):
        obs = Observation(images={"top": type(frame)(rgb=bad, camera=frame.camera)})  # type: ignore[arg-type]
        try:
            component.perceive(obs, rng=_rng())
        except InvalidInputError:
            continue
        _fail(component, f"an image of dtype {bad.dtype} and shape {bad.shape} was accepted; validate input")


# ---------------------------------------------------------------- representation
def _represent(component: ShapeRepresentation, ex: ContractExamples, percept: Percept | None = None) -> State:
    assert ex.goal is not None and ex.observation is not None
    return component.represent(percept or ex.percept or Percept(found=False, reason="none"),
                               goal=ex.goal, observation=ex.observation)


def _representation_examples(component: Component) -> ContractExamples | None:
    """The examples for a representation check, or None when the component supplies no goal/observation."""
    if not isinstance(component, ShapeRepresentation):
        _fail(component, "a representation check needs a ShapeRepresentation")
    ex = examples_for(component)
    return None if ex.goal is None or ex.observation is None else ex


def check_representation_spaces(component: Component) -> None:
    """The action space is a DiscreteSpace and the state space an IntegerBoxSpace."""
    assert isinstance(component, ShapeRepresentation)
    if not isinstance(component.action_space, DiscreteSpace):
        _fail(component, "action_space must be a manipipe.core.spaces.DiscreteSpace")
    if not isinstance(component.state_space, IntegerBoxSpace):
        _fail(component, "state_space must be a manipipe.core.spaces.IntegerBoxSpace")


def check_representation_state_in_space(component: Component) -> None:
    """States lie in the declared state space and valid_actions matches the action space."""
    ex = _representation_examples(component)
    if ex is None:
        return
    assert isinstance(component, ShapeRepresentation)
    state = _represent(component, ex)
    if not component.state_space.contains(state.values):
        _fail(component, "represent() returned values outside state_space")
    if state.valid_actions is not None and state.valid_actions.shape != (component.action_space.n,):
        _fail(component, "valid_actions must be a flat bool mask over the action space")


def check_representation_deterministic(component: Component) -> None:
    """The same inputs give the same state."""
    ex = _representation_examples(component)
    if ex is None:
        return
    assert isinstance(component, ShapeRepresentation)
    a = _represent(component, ex)
    b = _represent(fresh(component), ex)  # type: ignore[arg-type]
    if not np.array_equal(a.values, b.values):
        _fail(component, "the same percept and goal gave different states")


def check_representation_grasp_targets(component: Component) -> None:
    """Every action maps to a grasp target with that action and a finite world point."""
    ex = _representation_examples(component)
    if ex is None:
        return
    assert isinstance(component, ShapeRepresentation)
    state = _represent(component, ex)
    for action in range(component.action_space.n):
        target = component.grasp_target(state, action)
        if not isinstance(target, GraspTarget) or target.action != action:
            _fail(component, f"grasp_target(state, {action}) must return a GraspTarget for that action")
        if target.world is not None and not np.all(np.isfinite(target.world)):
            _fail(component, f"grasp_target(state, {action}) has a non-finite world point")
        if not target.void and state.valid_actions is not None and not state.valid_actions[action]:
            _fail(component, f"action {action} is marked invalid in valid_actions but its grasp is not void")


def check_representation_without_percept(component: Component) -> None:
    """A failed perception still gives a state (no object: an all-void state), not an exception."""
    ex = _representation_examples(component)
    if ex is None:
        return
    assert isinstance(component, ShapeRepresentation)
    try:
        state = _represent(component, ex, Percept(found=False, reason="no rope found: contract check"))
    except Exception as error:
        _fail(component, f"a not-found percept raised {type(error).__name__}: {error}")
        return
    if isinstance(state, RopeState) and state.current_grid.any():
        _fail(component, "with no rope perceived the current grid must be empty")


def check_representation_rejects_bad_input(component: Component) -> None:
    """Passing something that is not a Percept is an InvalidInputError."""
    ex = _representation_examples(component)
    if ex is None:
        return
    assert isinstance(component, ShapeRepresentation)
    try:
        component.represent("not a percept", goal=ex.goal, observation=ex.observation)  # type: ignore[arg-type]
    except InvalidInputError:
        return
    _fail(component, "represent() accepted a string as percept")


# ---------------------------------------------------------------- policy
def _policy_states(component: GraspPolicy) -> tuple[State, ...]:
    ex = examples_for(component)
    if not ex.states:
        _fail(component, "no example states for this action space: define contract_examples(rng)")
    return ex.states


def check_policy_actions_in_space(component: Component) -> None:
    """Actions are ints inside the action space, exploring or not."""
    assert isinstance(component, GraspPolicy)
    rng = _rng(3)
    for state in _policy_states(component):
        for explore in (True, False):
            for _ in range(10):
                action = component.act(state, rng=rng, explore=explore)
                if not component.action_space.contains(action):
                    _fail(component, f"act() returned {action!r}, outside the action space")


def check_policy_deterministic(component: Component) -> None:
    """The same states and seed give the same actions."""
    assert isinstance(component, GraspPolicy)
    states = _policy_states(component)
    other = fresh(component)
    assert isinstance(other, GraspPolicy)
    other.load_state_dict(component.state_dict())
    rng_a, rng_b = _rng(11), _rng(11)
    a = [component.act(s, rng=rng_a) for s in states for _ in range(5)]
    b = [other.act(s, rng=rng_b) for s in states for _ in range(5)]
    if a != b:
        _fail(component, "the same seed gave different actions; use only the rng passed to act()")


def check_policy_does_not_mutate_state(component: Component) -> None:
    """Acting leaves the state unchanged."""
    assert isinstance(component, GraspPolicy)
    for state in _policy_states(component):
        before = state.values.copy()
        component.act(state, rng=_rng())
        if not np.array_equal(before, state.values):
            _fail(component, "act() modified state.values in place")


def check_policy_learning(component: Component) -> None:
    """A learner (``learns = True``) changes with experience and reports float metrics; others ignore it."""
    assert isinstance(component, GraspPolicy)
    clone = fresh(component)
    assert isinstance(clone, GraspPolicy)
    states = _policy_states(component)
    transitions = example_transitions(states, clone.action_space, _rng(5))
    if not clone.learns:
        if any(clone.learn(t) for t in transitions):
            _fail(component, "learn() returned metrics although learns=False")
        return
    if type(clone)._learn is GraspPolicy._learn:
        _fail(component, "learns=True but _learn() is not implemented")
    before = _flatten(clone.state_dict())
    for t in transitions:
        metrics = clone.learn(t)
        if not isinstance(metrics, dict) or not all(isinstance(v, float) for v in metrics.values()):
            _fail(component, "learn() must return a dict of float metrics")
    if _flatten(clone.state_dict()) == before:
        _fail(component, "learning from 20 transitions left state_dict() unchanged")


def _flatten(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _flatten(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_flatten(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def check_policy_save_load_round_trip(component: Component) -> None:
    """Saving and loading gives a policy with the same state and the same greedy actions."""
    assert isinstance(component, GraspPolicy)
    trained = fresh(component)
    assert isinstance(trained, GraspPolicy)
    states = _policy_states(component)
    for t in example_transitions(states, trained.action_space, _rng(9)):
        trained.learn(t)
    with tempfile.TemporaryDirectory() as tmp:
        path = trained.save(Path(tmp) / "policy.ckpt")
        restored = fresh(component)
        assert isinstance(restored, GraspPolicy)
        restored.load(path)
    if _flatten(restored.state_dict()) != _flatten(trained.state_dict()):
        _fail(component, "state_dict() differs after save() + load()")
    greedy_a = [trained.act(s, rng=_rng(1), explore=False) for s in states]
    greedy_b = [restored.act(s, rng=_rng(1), explore=False) for s in states]
    if greedy_a != greedy_b:
        _fail(component, "greedy actions differ after save() + load()")


def check_policy_rejects_bad_input(component: Component) -> None:
    """A non-State, and a corrupt checkpoint, are InvalidInputErrors."""
    assert isinstance(component, GraspPolicy)
    try:
        component.act("not a state", rng=_rng())  # type: ignore[arg-type]
    except InvalidInputError:
        pass
    else:
        _fail(component, "act() accepted a string as state")
    if not component.learns:
        return
    with tempfile.TemporaryDirectory() as tmp:
        bad = Path(tmp) / "corrupt.ckpt"
        bad.write_bytes(b"\x00not a checkpoint\xff" * 8)
        try:
            fresh(component).load(bad)  # type: ignore[attr-defined]
        except InvalidInputError:
            return
        except Exception as error:
            _fail(component, f"a corrupt checkpoint raised {type(error).__name__}, not InvalidInputError: {error}")
        _fail(component, "a corrupt checkpoint was loaded without error")


# ---------------------------------------------------------------- release
def _example_grasp(state: RopeState) -> GraspTarget:
    assert state.current_path is not None and state.camera is not None
    k = len(state.current_path) // 3
    pixel = state.current_path[k]
    world = state.camera.pixel_to_plane(pixel[None, :], plane_z=state.table_height)[0]
    rows, cols = state.values.shape
    u, v = float(pixel[0]), float(pixel[1])
    i = min(rows - 1, int(v * rows / state.camera.height))
    j = min(cols - 1, int(u * cols / state.camera.width))
    return GraspTarget(action=i * cols + j, cell=(i, j), pixel=pixel, world=world, path_index=k)


def check_release_target_valid(component: Component) -> None:
    """A grasp on the rope releases at a finite point inside the image, with finite angles."""
    assert isinstance(component, ReleaseRule)
    for state in examples_for(component).states:
        if not isinstance(state, RopeState) or state.current_path is None or state.camera is None:
            continue
        target = component.release(state=state, grasp=_example_grasp(state))
        if target.world is None or not np.all(np.isfinite(target.world)):
            _fail(component, "the release world point must be finite")
        if not (np.isfinite(target.angle) and np.isfinite(target.rotation)):
            _fail(component, "release angle and rotation must be finite")
        if target.pixel is not None:
            u, v = target.pixel
            if not (-0.5 <= u <= state.camera.width + 0.5 and -0.5 <= v <= state.camera.height + 0.5):
                _fail(component, f"release pixel {target.pixel} is outside the image")


def check_release_deterministic(component: Component) -> None:
    """The same state and grasp give the same release."""
    assert isinstance(component, ReleaseRule)
    for state in examples_for(component).states:
        if not isinstance(state, RopeState) or state.current_path is None:
            continue
        grasp = _example_grasp(state)
        a = component.release(state=state, grasp=grasp)
        b = component.release(state=state, grasp=grasp)
        if not (np.array_equal(a.world, b.world) and a.angle == b.angle):  # type: ignore[arg-type]
            _fail(component, "the same grasp gave different releases")


def check_release_rejects_bad_input(component: Component) -> None:
    """A non-State is an InvalidInputError."""
    assert isinstance(component, ReleaseRule)
    grasp = GraspTarget(action=0, cell=(0, 0))
    try:
        component.release(state="not a state", grasp=grasp)  # type: ignore[arg-type]
    except InvalidInputError:
        return
    _fail(component, "release() accepted a string as state")


# ---------------------------------------------------------------- task
def _goal_context() -> GoalContext:
    camera = example_camera(320, 200)
    return GoalContext(rope_length=0.5, camera=camera, table_height=0.0)


def check_task_goals_seeded(component: Component) -> None:
    """Goals exist and the same seed gives the same goals."""
    assert isinstance(component, Task)
    own = getattr(type(component), "contract_goal_context", None)
    context = own() if callable(own) else _goal_context()
    a = component.goals(context=context, rng=_rng(4))
    b = fresh(component).goals(context=context, rng=_rng(4))  # type: ignore[attr-defined]
    if not a:
        _fail(component, "goals() returned no goals")
    if [g.name for g in a] != [g.name for g in b] or any(
        hasattr(x, "points") and not np.array_equal(x.points, y.points) for x, y in zip(a, b, strict=True)
    ):
        _fail(component, "the same seed gave different goals")


def check_task_reward_finite(component: Component) -> None:
    """Rewards are finite floats and success is a bool on the example states."""
    assert isinstance(component, Task)
    states = examples_for(component).states
    for s, s2 in itertools.pairwise(states):
        for action in (0, int(np.flatnonzero(s.values.reshape(-1))[0]) if s.values.any() else 0):
            reward = component.reward(state=s, action=action, next_state=s2)
            if not isinstance(reward, float):
                _fail(component, "reward() must return a float")
        if not isinstance(component.is_success(s), bool):
            _fail(component, "is_success() must return a bool")


def check_task_rejects_bad_context(component: Component) -> None:
    """Goals for an impossible context raise an InputError rather than something obscure."""
    assert isinstance(component, Task)
    if callable(getattr(type(component), "contract_goal_context", None)):
        return
    try:
        component.goals(context=GoalContext(), rng=_rng())
    except InputError:
        return
    except Exception as error:
        _fail(component, f"an empty GoalContext raised {type(error).__name__}, not an InputError: {error}")


ROLE_CHECKS: dict[str, tuple[Check, ...]] = {
    "perception": (
        check_perception_finds_object,
        check_perception_deterministic,
        check_perception_leaves_input_untouched,
        check_perception_reports_nothing_found,
        check_perception_rejects_bad_image,
    ),
    "representation": (
        check_representation_spaces,
        check_representation_state_in_space,
        check_representation_deterministic,
        check_representation_grasp_targets,
        check_representation_without_percept,
        check_representation_rejects_bad_input,
    ),
    "policy": (
        check_policy_actions_in_space,
        check_policy_deterministic,
        check_policy_does_not_mutate_state,
        check_policy_learning,
        check_policy_save_load_round_trip,
        check_policy_rejects_bad_input,
    ),
    "release": (check_release_target_valid, check_release_deterministic, check_release_rejects_bad_input),
    "task": (check_task_goals_seeded, check_task_reward_finite, check_task_rejects_bad_context),
    "simulator": (),
    "primitive": (),
    "planner": (),
}
"""Role-specific checks; the simulator suite lives in ``simulator_checks``, the planner suite in ``planner_checks``
(on the planar arm of ``planar_arm``), the primitive suite in ``primitive_checks`` (on the point gripper of
``point_gripper``)."""


from .planner_checks import PLANNER_CHECKS  # noqa: E402 - it imports this module's helpers
from .primitive_checks import PRIMITIVE_CHECKS  # noqa: E402 - it imports this module's helpers
from .simulator_checks import SIMULATOR_CHECKS  # noqa: E402 - it imports this module's helpers

ROLE_CHECKS["simulator"] = SIMULATOR_CHECKS
ROLE_CHECKS["planner"] = PLANNER_CHECKS
ROLE_CHECKS["primitive"] = PRIMITIVE_CHECKS


def checks_for(component: Component) -> tuple[Check, ...]:
    """Every check that applies to ``component``: the common ones, then its role's."""
    return COMMON_CHECKS + ROLE_CHECKS.get(component.role, ())
