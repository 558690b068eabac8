"""The conveyor cell on both real engines: objects ride the belt at its speed, the beams see a pass, perception
reads it.

Real MuJoCo and PyBullet scenes of the task's own description (the Panda beside the belt, three
trimesh objects, 33 beams); each test resets a scenario and steps the physics.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from manipipe.core.interfaces.simulator import Scene
from manipipe.core.types import Scenario
from manipipe.plugins.tasks.conveyor.config import ALIGNMENTS, SHAPES, SPEEDS, ConveyorSceneConfig, ProximityConfig
from manipipe.plugins.tasks.conveyor.goals import ConveyorGoal
from manipipe.plugins.tasks.conveyor.perception import ProximityPerception
from manipipe.plugins.tasks.conveyor.scene import ConveyorCell
from manipipe.plugins.tasks.conveyor.sensing import detect_passage

BACKENDS = ("mujoco", "pybullet")


def _scene(backend: str, config: ConveyorSceneConfig) -> Scene:
    if backend == "mujoco":
        from manipipe.plugins.simulators.mujoco.simulator import MujocoSimulator

        return MujocoSimulator({}).create_scene(ConveyorCell(config).description(), seed=0)
    from manipipe.plugins.simulators.pybullet.simulator import PybulletSimulator

    return PybulletSimulator({}).create_scene(ConveyorCell(config).description(), seed=0)


@pytest.fixture(scope="module", params=BACKENDS)
def scene(request: pytest.FixtureRequest) -> Iterator[Scene]:
    built = _scene(request.param, ConveyorSceneConfig())
    yield built
    built.close()


def _reset(scene: Scene, shape: str, speed: str, alignment: str, seed: int = 0) -> None:
    goal = ConveyorGoal(name=f"{shape}-{speed}-{alignment}", shape=shape, speed=speed, alignment=alignment)
    scene.reset(seed=seed, scenario=Scenario(name="test", goal=goal, seed=seed))


def _wait_for_pass(scene: Scene, limit: float = 12.0) -> float:
    waited = 0.0
    while waited < limit:
        passage = detect_passage(scene.read_sensors().sensor_history)
        if passage is not None and passage.complete:
            return waited
        waited += scene.advance(0.05)
    raise AssertionError("no complete pass within the limit")


@pytest.mark.parametrize("shape", SHAPES)
def test_objects_ride_the_belt_at_its_speed(scene: Scene, shape: str) -> None:
    _reset(scene, shape, "medium", "center")
    scene.advance(0.5)  # landed and carried along
    before = scene.observe()
    scene.advance(2.0)
    after = scene.observe()
    assert before.ground_truth is not None and after.ground_truth is not None
    moved = after.ground_truth.object_poses[shape].position - before.ground_truth.object_poses[shape].position
    speed = moved[0] / (after.time - before.time)
    assert speed == pytest.approx(0.10, rel=0.05), f"{shape} rides at {speed:.4f} m/s on a 0.10 m/s belt"
    assert abs(moved[1]) < 0.01 and abs(moved[2]) < 0.005


def test_objects_have_the_same_mesh_and_mass_on_every_engine() -> None:
    description = ConveyorCell(ConveyorSceneConfig()).description()
    free = {part.name: part for part in description.objects if part.mass > 0}
    assert set(free) == set(SHAPES)
    assert all(part.kind == "mesh" and part.vertices is not None for part in free.values())
    assert free["cuboid"].mass == pytest.approx(500 * 0.045 * 0.045 * 0.05, rel=1e-6)


def test_the_beams_see_a_pass_and_not_an_empty_belt(scene: Scene) -> None:
    _reset(scene, "cuboid", "fast", "left")
    history = scene.read_sensors().sensor_history
    assert history is not None and not any((v >= 0).any() for v in history.values.values()), "an empty belt is seen"
    _wait_for_pass(scene)
    history = scene.read_sensors().sensor_history
    assert history is not None
    seen = {name for name, values in history.values.items() if (values >= 0).any()}
    assert {"gate_0", "gate_1"} <= seen
    row = sorted(name for name in seen if name.startswith("array_"))
    assert 3 <= len(row) <= 7, row  # a 4.5 cm cuboid under 1 cm beams
    assert min(int(name[-2:]) for name in row) > 15, "a left-lane object is seen by the left beams (+y)"


@pytest.mark.parametrize(("shape", "speed", "alignment"), [
    ("cuboid", "slow", "right"), ("cylinder", "medium", "left"), ("sphere", "fast", "center"),
    ("cuboid", "fast", "center"), ("cylinder", "slow", "center"), ("sphere", "medium", "right"),
    ("sphere", "slow", "left"),
])
def test_perception_classifies_scripted_passes(scene: Scene, shape: str, speed: str, alignment: str) -> None:
    _reset(scene, shape, speed, alignment, seed=3)
    perception = ProximityPerception()
    early = perception.perceive(scene.read_sensors(), rng=np.random.default_rng(0))
    assert not early.found and "no object" in early.reason
    _wait_for_pass(scene)
    percept = perception.perceive(scene.read_sensors(), rng=np.random.default_rng(0))
    assert percept.found, percept.reason
    f = percept.features
    assert (f["shape_class"], f["speed_class"], f["alignment_class"]) == (shape, speed, alignment)
    assert f["speed"] == pytest.approx({"slow": 0.05, "medium": 0.10, "fast": 0.15}[speed], rel=0.03)
    assert SPEEDS.index(speed) == f["speed_index"] and ALIGNMENTS.index(alignment) == f["alignment_index"]


def test_perception_copes_with_seeded_noise_and_dropout() -> None:
    config = ConveyorSceneConfig(noise_std=0.001, dropout=0.05)
    scene = _scene("mujoco", config)
    try:
        perception = ProximityPerception(ProximityConfig())
        right = 0
        for seed, (shape, speed, alignment) in enumerate([("cuboid", "fast", "left"), ("sphere", "medium", "right"),
                                                          ("cylinder", "slow", "center")]):
            _reset(scene, shape, speed, alignment, seed=seed)
            first = scene.read_sensors().sensor_history
            _wait_for_pass(scene)
            history = scene.read_sensors().sensor_history
            assert history is not None and first is not None
            assert any(((v < 0) & (np.roll(v, 1) >= 0) & (np.roll(v, -1) >= 0)).any()
                       for v in history.values.values()), "dropout loses readings inside a pass"
            f = perception.perceive(scene.read_sensors(), rng=np.random.default_rng(0)).features
            right += (f["shape_class"], f["speed_class"], f["alignment_class"]) == (shape, speed, alignment)
        assert right == 3
        # The same seed gives the same corrupted readings.
        _reset(scene, "cuboid", "fast", "left", seed=0)
        _wait_for_pass(scene)
        a = scene.read_sensors().sensor_history
        _reset(scene, "cuboid", "fast", "left", seed=0)
        _wait_for_pass(scene)
        b = scene.read_sensors().sensor_history
        assert a is not None and b is not None
        assert all(np.array_equal(a.values[k], b.values[k]) for k in a.values)
    finally:
        scene.close()
