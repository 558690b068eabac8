"""Inputs of the conveyor domain for manipipe's contract-test kit (the components' ``contract_examples(rng)``).

The observation is the sensor history of a cuboid riding the default cell's belt in a random lane,
at the medium speed, under the gate and the downward row: each beam's reading computed exactly
(ray against the axis-aligned box) at the cell's sampling period. Imported only by the
``contract_examples`` classmethods, so the components never import the kit.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from manipipe.core.testing import ContractExamples
from manipipe.core.types import Observation, SensorSeries

from .config import ALIGNMENTS, ConveyorConfig
from .goals import ConveyorGoal
from .perception import ProximityPerception
from .representation import PhaseTupleRepresentation
from .scene import ConveyorCell

__all__ = ["conveyor_examples", "cuboid_pass"]


def cuboid_pass(cell: ConveyorCell, *, lateral: float, speed: float, duration: float,
                empty: bool = False) -> SensorSeries:
    """The beams' readings while an axis-aligned cuboid rides from ``entry_x`` at ``speed`` (none seen if ``empty``)."""
    c = cell.config
    hx, hy, hz = (0.5 * e for e in c.cuboid)
    times = np.arange(0.0, duration, c.sample_period)
    centre_x = c.entry_x + speed * times
    sensors = cell.sensors()
    values: dict[str, np.ndarray] = {}
    rays: dict[str, np.ndarray] = {}
    for sensor in sensors:
        origin, direction = np.asarray(sensor.origin, float), np.asarray(sensor.direction, float)
        rays[sensor.name] = np.concatenate([origin, direction / np.linalg.norm(direction), [sensor.max_range]])
        reading = np.full(times.shape, -1.0)
        if not empty:
            if abs(direction[2]) < 0.5:  # a gate beam along +y at height origin z
                inside = (np.abs(centre_x - origin[0]) <= hx) & (origin[2] - cell.belt_top <= 2 * hz)
                reading[inside] = (lateral - hy) - origin[1]
            else:  # a downward beam
                inside = (np.abs(centre_x - origin[0]) <= hx) & (abs(origin[1] - lateral) <= hy)
                reading[inside] = origin[2] - (cell.belt_top + 2 * hz)
        values[sensor.name] = reading
    return SensorSeries(times=times, values=values, rays=rays)


def conveyor_examples(rng: np.random.Generator) -> ContractExamples:
    """A cuboid's pass in a random lane, the blank belt, the percept, and pre-pick, pick and placed states."""
    config = ConveyorConfig()
    cell = ConveyorCell(config.scene)
    alignment = str(rng.choice(ALIGNMENTS))
    lateral = cell.lane_y(alignment) + float(rng.uniform(-0.005, 0.005))
    speed = config.scene.speeds["medium"]
    duration = (config.scene.array_x - config.scene.entry_x + 0.2) / speed
    series = cuboid_pass(cell, lateral=lateral, speed=speed, duration=duration)
    blank = cuboid_pass(cell, lateral=lateral, speed=speed, duration=duration, empty=True)
    end = float(series.times[-1])
    goal = ConveyorGoal(name=f"cuboid-medium-{alignment}", shape="cuboid", speed="medium", alignment=alignment,
                        best_pre_pick=3 * ALIGNMENTS.index(alignment), best_pick=3 * ALIGNMENTS.index(alignment))
    perception, representation = ProximityPerception(), PhaseTupleRepresentation()

    def observed(controller: Mapping[str, object]) -> Observation:
        return Observation(sensor_history=series, time=end, controller=controller)

    observation = observed({"phase": "pre_pick"})
    percept = perception.perceive(observation, rng=rng)
    controllers: list[Mapping[str, object]] = [{"phase": "pre_pick"},
                                               {"phase": "pick", "coordinate": goal.best_pre_pick},
                                               {"phase": "placed", "coordinate": goal.best_pre_pick}]
    states = tuple(representation.represent(percept, goal=goal, observation=observed(controller))
                   for controller in controllers)
    grasps = tuple(representation.grasp_target(state, int(rng.integers(representation.action_space.n)))
                   for state in states)
    return ContractExamples(observation=observation, blank_observation=Observation(sensor_history=blank, time=end),
                            percept=percept, goal=goal,
                            states=states, action_space=representation.action_space, grasps=grasps)
