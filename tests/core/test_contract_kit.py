"""The contract-test kit itself: skips, expected failures, the skip warning and failure messages."""

from __future__ import annotations

import re
import textwrap
from typing import ClassVar

import numpy as np
import pytest

from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces import GraspPolicy, ReleaseRule, Task
from manipipe.core.spaces import DiscreteSpace
from manipipe.core.testing import (
    ContractError,
    ContractExamples,
    ContractSkipWarning,
    SkipCheck,
    check_component,
    checks_for,
    examples_for,
    parametrize_with_checks,
)
from manipipe.core.types import Execution, Goal, GoalContext, GraspTarget, ReleaseTarget, State

pytest_plugins = ["pytester"]

SPACE = DiscreteSpace.grid(4, 5)


class ReleaseWhereGrasped(ReleaseRule):
    """Lets go where it grasped, turning nothing."""

    def _release(self, *, state: State, grasp: GraspTarget) -> ReleaseTarget:
        return ReleaseTarget(pixel=grasp.pixel, world=grasp.world, angle=grasp.angle, rotation=0.0)


class OwnStatesOnlyRelease(ReleaseWhereGrasped):
    """Refuses every state but its own kind, and supplies none: the release checks cannot apply."""

    def _release(self, *, state: State, grasp: GraspTarget) -> ReleaseTarget:
        raise InvalidInputError("own_states_only: needs a state of its own kind")


class ReleaseWithoutWorldPoint(ReleaseRule):
    """Forgets to say where to let go."""

    def _release(self, *, state: State, grasp: GraspTarget) -> ReleaseTarget:
        return ReleaseTarget(pixel=grasp.pixel, world=None, angle=float("nan"))


class FirstValidCell(GraspPolicy):
    """Grasps the first valid action."""

    def _act(self, state: State, *, rng: np.random.Generator, explore: bool) -> int:
        valid = np.flatnonzero(state.valid_actions) if state.valid_actions is not None else [0]
        return int(valid[0])


class GlobalRandomPolicy(FirstValidCell):
    """Explores with numpy's global generator, and says so."""

    contract_xfail: ClassVar[dict[str, str]] = {"check_policy_deterministic": "draws from the global RNG"}

    def _act(self, state: State, *, rng: np.random.Generator, explore: bool) -> int:
        if explore:
            return int(np.random.randint(self.action_space.n))
        return super()._act(state, rng=rng, explore=explore)


class WronglyDeclaredPolicy(FirstValidCell):
    """Declares an expected failure of a check it passes."""

    contract_xfail: ClassVar[dict[str, str]] = {"check_policy_deterministic": "was random once"}


class UnknownCheckDeclared(FirstValidCell):
    """Declares an expected failure of a check that does not exist."""

    contract_xfail: ClassVar[dict[str, str]] = {"check_policy_flies": "no wings"}


class BadExamplesPolicy(FirstValidCell):
    """Its contract_examples returns the wrong thing."""

    @classmethod
    def contract_examples(cls, rng: np.random.Generator) -> object:
        return [State(values=np.zeros((4, 5), dtype=np.uint8))]


class OwnStatesPolicy(FirstValidCell):
    """Brings examples of its own, for a 2 x 2 grid."""

    @classmethod
    def contract_examples(cls, rng: np.random.Generator) -> ContractExamples:
        states = (State(values=np.array([[0, 1], [2, 3]], dtype=np.uint8), valid_actions=np.array([0, 1, 1, 1], bool)),)
        return ContractExamples(states=states, action_space=DiscreteSpace.grid(2, 2))


class FixedGoalTask(Task):
    """One fixed goal whatever the scene; success when every value is 3; no examples of its own."""

    def _goals(self, *, context: GoalContext, rng: np.random.Generator) -> list[Goal]:
        return [Goal(name="all_three")]

    def _execute(self, *, state, grasp, release, scene, primitives, planner) -> Execution:
        return Execution(results={})

    def _reward(self, *, state, action, next_state, results) -> float:
        return float(np.sum(next_state.values == 3) - np.sum(state.values == 3))

    def is_success(self, state: State) -> bool:
        return bool(np.all(state.values == 3))


def _params(component):
    """The ``pytest.param`` sets :func:`parametrize_with_checks` makes for ``component``, by check name."""
    mark = parametrize_with_checks([component])
    return {param.values[1].__name__: param for param in mark.args[1]}


def test_a_check_that_cannot_apply_is_a_pytest_skip_with_its_reason():
    param = _params(OwnStatesOnlyRelease())["check_release_target_valid"]
    component, check = param.values
    with pytest.raises(pytest.skip.Exception, match="refused the kit's generic states and grasps") as info:
        check(component)
    assert "own_states_only: needs a state of its own kind" in str(info.value)
    assert "contract_examples(rng)" in str(info.value)


def test_the_bare_check_raises_skip_check():
    check = dict((c.__name__, c) for c in checks_for(OwnStatesOnlyRelease()))["check_release_deterministic"]
    with pytest.raises(SkipCheck, match="refused the kit's generic"):
        check(OwnStatesOnlyRelease())


def test_a_declared_expected_failure_is_a_strict_xfail():
    params = _params(GlobalRandomPolicy(action_space=SPACE))
    (mark,) = params["check_policy_deterministic"].marks
    assert mark.name == "xfail"
    assert mark.kwargs == {"reason": "draws from the global RNG", "strict": True}
    assert all(not p.marks for name, p in params.items() if name != "check_policy_deterministic")


def test_check_component_does_not_count_an_expected_failure():
    check_component(GlobalRandomPolicy(action_space=SPACE))


def test_check_component_fails_an_expected_failure_that_passes():
    with pytest.raises(ContractError) as info:
        check_component(WronglyDeclaredPolicy(action_space=SPACE))
    message = str(info.value)
    assert "check_policy_deterministic was declared an expected failure but passed" in message
    assert "remove it from contract_xfail" in message


def test_declaring_an_unknown_check_is_an_error():
    with pytest.raises(ContractError, match="check_policy_flies, not a check of the role 'policy'"):
        check_component(UnknownCheckDeclared(action_space=SPACE))
    with pytest.raises(ContractError, match="check_policy_flies"):
        parametrize_with_checks([UnknownCheckDeclared(action_space=SPACE)])


def test_check_component_warns_once_listing_the_skips():
    with pytest.warns(ContractSkipWarning) as record:
        check_component(OwnStatesOnlyRelease())
    assert len(record) == 1
    message = str(record[0].message)
    assert "2 contract check(s) skipped" in message
    assert "- check_release_target_valid:" in message and "- check_release_deterministic:" in message


def test_a_clean_component_passes_without_skips(recwarn):
    check_component(ReleaseWhereGrasped())
    check_component(FirstValidCell(action_space=SPACE))
    assert not [w for w in recwarn if issubclass(w.category, ContractSkipWarning)]


def test_a_careless_component_fails_with_a_message_naming_the_check():
    with pytest.raises(ContractError) as info:
        check_component(ReleaseWithoutWorldPoint())
    message = str(info.value)
    assert "- check_release_target_valid: ReleaseWithoutWorldPoint: the release world point must be given" in message
    assert "check_release_deterministic" not in message  # the same (missing) point each time
    assert "check_release_rejects_bad_input" not in message


def test_generic_states_follow_the_policy_action_space():
    states = examples_for(FirstValidCell(action_space=SPACE)).states
    assert states and all(s.values.shape == (4, 5) and s.valid_actions.shape == (20,) for s in states)
    assert all(s.values.max() <= 3 and s.valid_actions.any() for s in states)
    vector = examples_for(FirstValidCell(action_space=DiscreteSpace(3))).states
    assert all(s.values.ndim == 1 and s.valid_actions.shape == (3,) for s in vector)


def test_contract_examples_of_the_wrong_type_fail():
    with pytest.raises(ContractError, match=r"contract_examples\(rng\) must return a manipipe\.core\.testing"):
        check_component(BadExamplesPolicy(action_space=SPACE))


def test_own_examples_for_another_action_space_skip_the_policy_checks():
    with pytest.warns(ContractSkipWarning, match="gives states for the action space"):
        check_component(OwnStatesPolicy(action_space=SPACE))
    check_component(OwnStatesPolicy(action_space=DiscreteSpace.grid(2, 2)))


def test_a_task_without_own_states_skips_its_reward_check():
    with pytest.warns(ContractSkipWarning) as record:
        check_component(FixedGoalTask())
    message = str(record[0].message)
    assert "1 contract check(s) skipped" in message
    assert "check_task_reward_finite" in message and "contract_examples(rng)" in message


def test_the_outcomes_in_a_pytest_run(pytester):
    pytester.makepyfile(test_kit_outcomes=textwrap.dedent("""
        from typing import ClassVar

        import numpy as np

        from manipipe.core.errors import InvalidInputError
        from manipipe.core.interfaces import GraspPolicy, ReleaseRule
        from manipipe.core.spaces import DiscreteSpace
        from manipipe.core.testing import parametrize_with_checks
        from manipipe.core.types import ReleaseTarget


        class OwnStatesOnlyRelease(ReleaseRule):
            '''Refuses the kit's generic states.'''

            def _release(self, *, state, grasp):
                raise InvalidInputError("needs a state of its own kind")


        class GlobalRandomPolicy(GraspPolicy):
            '''Explores with the global RNG.'''

            contract_xfail: ClassVar[dict[str, str]] = {"check_policy_deterministic": "global RNG"}

            def _act(self, state, *, rng, explore):
                return int(np.random.randint(self.action_space.n)) if explore else 0


        class DeterministicPolicy(GraspPolicy):
            '''Always action 0, but declares it is random.'''

            contract_xfail: ClassVar[dict[str, str]] = {"check_policy_deterministic": "random once"}

            def _act(self, state, *, rng, explore):
                return 0


        SPACE = DiscreteSpace.grid(3, 3)


        @parametrize_with_checks([OwnStatesOnlyRelease(), GlobalRandomPolicy(action_space=SPACE),
                                  DeterministicPolicy(action_space=SPACE)])
        def test_contract(component, check):
            check(component)
    """))
    result = pytester.runpytest_inprocess("-rsxf", "-p", "no:cacheprovider")
    n_release, n_policy = 7 + 3, 7 + 6
    result.assert_outcomes(passed=(n_release - 2) + 2 * (n_policy - 1), skipped=2, xfailed=1, failed=1)
    result.stdout.fnmatch_lines([
        "*XPASS(strict)*random once*",
        "*SKIPPED*OwnStatesOnlyRelease refused the kit's generic states and grasps*",
        "*XFAIL*policy:GlobalRandomPolicy-check_policy_deterministic*global RNG*",
        "*FAILED*policy:DeterministicPolicy-check_policy_deterministic*",
    ])


def _remembering_threshold(*, restores: bool, forgets: bool) -> type:
    """A threshold perception that, after a void grasp, reports nothing found; its memory may not round-trip."""
    from manipipe.core.types import Observation, Percept
    from manipipe.plugins.perception.threshold.segmenter import ThresholdPerception

    class Remembering(ThresholdPerception):
        def __init__(self, config=None) -> None:
            super().__init__(config)
            self.missed = 0

        def begin_episode(self) -> None:
            if forgets:
                self.missed = 0

        def observe_outcome(self, outcome) -> None:
            self.missed += int(outcome.void_grasp)

        def memory_state(self):
            return {"missed": self.missed}

        def load_memory_state(self, state) -> None:
            if restores:
                self.missed = 0 if state is None else int(state["missed"])

        def _perceive(self, observation: Observation, *, rng: np.random.Generator) -> Percept:
            if self.missed:
                return Percept(found=False, reason="every cable in view was grasped in vain")
            return super()._perceive(observation, rng=rng)

    return Remembering


@pytest.mark.parametrize(("restores", "forgets", "wrong"), [
    (True, True, None), (False, True, "load_memory_state() must put back"), (True, False, "after begin_episode()")])
def test_a_perception_whose_memory_does_not_round_trip_fails_the_memory_check(restores, forgets, wrong):
    from manipipe.core.testing.base import ContractViolationError
    from manipipe.core.testing.perception_checks import check_perception_memory_round_trips

    component = _remembering_threshold(restores=restores, forgets=forgets)()
    if wrong is None:
        check_perception_memory_round_trips(component)
        return
    with pytest.raises(ContractViolationError, match=re.escape(wrong)):
        check_perception_memory_round_trips(component)
