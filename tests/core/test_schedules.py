from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

from manipipe.core.errors import InvalidInputError
from manipipe.core.schedules import EpsilonSchedule


def test_defaults_match_the_paper():
    schedule = EpsilonSchedule()
    assert (schedule.start, schedule.end, schedule.steps, schedule.kind) == (0.7, 0.1, 300, "linear")
    assert schedule.value(0) == 0.7
    assert schedule.value(300) == 0.1


def test_linear_values_exactly():
    schedule = EpsilonSchedule(start=1.0, end=0.0, steps=4)
    assert [schedule.value(t) for t in range(7)] == [1.0, 0.75, 0.5, 0.25, 0.0, 0.0, 0.0]


def test_linear_midpoint_and_after_end():
    schedule = EpsilonSchedule(start=0.7, end=0.1, steps=300)
    assert schedule.value(150) == pytest.approx(0.4, abs=1e-12)
    assert schedule.value(299) == pytest.approx(0.7 - 0.6 * 299 / 300, abs=1e-12)
    assert schedule.value(10_000) == 0.1


def test_exponential_values_exactly():
    schedule = EpsilonSchedule(start=0.8, end=0.1, steps=3, kind="exponential")
    assert schedule.value(0) == 0.8
    assert schedule.value(1) == pytest.approx(0.4, rel=1e-12)
    assert schedule.value(2) == pytest.approx(0.2, rel=1e-12)
    assert schedule.value(3) == 0.1
    assert schedule.value(50) == 0.1


def test_exponential_is_geometric():
    schedule = EpsilonSchedule(start=0.7, end=0.1, steps=10, kind="exponential")
    ratio = (0.1 / 0.7) ** 0.1
    for t in range(10):
        assert schedule.value(t) == pytest.approx(0.7 * ratio**t, rel=1e-12)
        assert schedule.value(t) >= 0.1


def test_rising_schedule_stops_at_end():
    schedule = EpsilonSchedule(start=0.1, end=0.5, steps=2)
    assert [schedule.value(t) for t in range(4)] == [0.1, pytest.approx(0.3), 0.5, 0.5]


def test_constant_schedule():
    schedule = EpsilonSchedule(start=0.2, end=0.2, steps=1)
    assert schedule.value(0) == schedule.value(5) == 0.2


@pytest.mark.parametrize(
    "params",
    [
        {"start": 1.5},
        {"end": -0.1},
        {"steps": 0},
        {"kind": "cosine"},
        {"unknown": 1},
        {"start": math.nan},
        {"kind": "exponential", "end": 0.0},
    ],
)
def test_invalid_parameters_are_refused(params):
    with pytest.raises(ValidationError):
        EpsilonSchedule(**params)


@pytest.mark.parametrize("step", [-1, 1.5, True])
def test_invalid_step(step):
    with pytest.raises(InvalidInputError, match="step"):
        EpsilonSchedule().value(step)


def test_frozen_and_round_trips_through_a_dict():
    schedule = EpsilonSchedule(start=0.5, end=0.05, steps=10, kind="exponential")
    assert EpsilonSchedule.model_validate(schedule.model_dump()) == schedule
    with pytest.raises(ValidationError):
        schedule.start = 0.1  # type: ignore[misc]
