"""The rope scene's ``hard`` appearance, described once for every engine: any colours, other cables, moved lights."""

from __future__ import annotations

import numpy as np

from manipipe.core.scenes.appearance import photo_texture
from manipipe.plugins.tasks.rope_reshape.scene import describe, distractor_cable_ends
from manipipe.plugins.tasks.rope_reshape.scene_config import RopeOnTableConfig

HARD = RopeOnTableConfig.model_validate({"appearance": {"table": "hard", "cables": 3, "distractors": 4,
                                                        "texture_size": 64}})


def test_one_seed_gives_one_scene_and_seeds_differ() -> None:
    a, b, c = describe(HARD, seed=5), describe(HARD, seed=5), describe(HARD, seed=6)
    assert a.texture is not None and b.texture is not None and c.texture is not None
    np.testing.assert_array_equal(a.texture, b.texture)
    assert a.cable is not None and b.cable is not None and c.cable is not None
    assert a.cable.colour == b.cable.colour and a.objects == b.objects and a.lighting == b.lighting
    assert a.cable.colour != c.cable.colour and a.lighting != c.lighting


def test_ropes_of_any_colour_and_a_third_close_to_the_table() -> None:
    scenes = [describe(HARD, seed=s) for s in range(60)]
    colours = np.array([s.cable.colour for s in scenes if s.cable is not None])
    assert colours.std(axis=0).min() > 0.15  # not one rope colour: spread over every channel
    assert (colours.mean(axis=1) > 0.6).sum() >= 5  # light ropes too, not only dark ones
    close = [np.linalg.norm(np.array(s.cable.colour) - s.texture.reshape(-1, 3).mean(axis=0) / 255.0) <= 0.2 + 1e-9
             for s in scenes if s.cable is not None and s.texture is not None]
    assert 10 <= sum(close) <= 35


def test_other_cables_lie_across_the_view_over_and_under_the_rope() -> None:
    heights: list[float] = []
    for seed in range(10):
        scene = describe(HARD, seed=seed)
        groups = scene.object_groups()
        cables = [scene.objects[i] for i in groups.get("cable", ()) if scene.objects[i].name.startswith("cable_")]
        assert {o.name.split("_")[1] for o in cables} <= {"0", "1", "2"} and len(cables) >= 10
        assert all(o.kind == "capsule" and not o.collides for o in cables)
        x0, x1, y0, y1 = HARD.workspace()
        assert all(x0 <= o.position[0] <= x1 and y0 <= o.position[1] <= y1 for o in cables)
        heights += [o.position[2] - o.size[0] - HARD.table.height for o in cables]
    radius = HARD.rope.radius
    assert any(h > radius for h in heights) and any(h < 0.0 for h in heights)  # over the rope, and under it


def test_each_other_cable_has_two_end_points_where_its_chain_of_capsules_stops() -> None:
    for seed in range(6):
        scene = describe(HARD, seed=seed)
        chains: dict[str, list[np.ndarray]] = {}
        for o in scene.objects:
            if o.name.startswith("cable_"):
                chains.setdefault(o.name.split("_")[1], []).append(np.array(o.position))
        ends = distractor_cable_ends(scene)
        assert ends.shape == (2 * len(chains), 3)
        for k, centres in enumerate(chains[c] for c in sorted(chains, key=int)):
            first, last = ends[2 * k], ends[2 * k + 1]
            assert np.linalg.norm(first - centres[1]) > np.linalg.norm(centres[0] - centres[1]) + 1e-4  # beyond
            assert np.linalg.norm(last - centres[-2]) > np.linalg.norm(centres[-1] - centres[-2]) + 1e-4
            step = np.linalg.norm(centres[1] - centres[0])  # an end is half a capsule from its centre
            assert 0.3 * step < np.linalg.norm(first - centres[0]) < 0.7 * step
            np.testing.assert_allclose([first[2], last[2]], centres[0][2])  # at the cable's height
    assert distractor_cable_ends(describe(RopeOnTableConfig(), seed=0)).shape == (0, 3)


def test_hard_lights_come_from_many_directions_with_tints() -> None:
    lights = [describe(HARD, seed=s).lighting for s in range(30)]
    tilts = [np.degrees(np.arccos(-d.direction[2] / np.linalg.norm(d.direction))) for d in lights]
    assert max(tilts) > 30.0 and min(tilts) < 15.0
    assert len({d.colour for d in lights}) == 30 and all(min(d.colour) >= 0.6 for d in lights)
    assert all(max(d.colour) == 1.0 for d in lights)  # tinted, never dimmed by the colour


def test_other_appearances_are_unchanged_by_the_hard_one() -> None:
    for look in ("plain", "textured", "cluttered"):
        scene = describe(RopeOnTableConfig.model_validate({"appearance": {"table": look}}), seed=3)
        assert scene.cable is not None and scene.cable.colour == RopeOnTableConfig().rope.colour
        assert scene.lighting == RopeOnTableConfig().lighting
        wires = [o for o in scene.objects if o.kind == "capsule"]
        assert scene.object_groups() == ({"cable": tuple(scene.objects.index(o) for o in wires)} if wires else {})


def test_photo_textures_span_dark_to_bright_and_every_hue() -> None:
    means = np.array([photo_texture(32, np.random.default_rng(s)).reshape(-1, 3).mean(axis=0) for s in range(40)])
    brightness = means.mean(axis=1)
    assert brightness.min() < 90 and brightness.max() > 170
    assert (means.argmax(axis=1) == 0).any() and (means.argmax(axis=1) == 1).any() and (means.argmax(axis=1) == 2).any()


def test_a_third_of_the_hard_ropes_are_banded_without_changing_the_rest_of_the_scene() -> None:
    scenes = [describe(HARD, seed=s) for s in range(60)]
    banded = [s.cable for s in scenes if s.cable is not None and s.cable.pattern]
    assert 12 <= len(banded) <= 30
    assert {len(c.pattern) for c in banded} == {1, 2}
    assert all(0.015 <= c.pattern_length <= 0.06 for c in banded)
    cable = banded[0]
    colours = cable.segment_colours()
    assert len(colours) == cable.segments and set(colours) == {cable.colour, *cable.pattern}
    plain = RopeOnTableConfig.model_validate({**HARD.model_dump(), "appearance": {**HARD.appearance.model_dump(),
                                                                                  "patterned": 0.0}})
    for seed in range(10):  # the bands come from a stream of their own
        a, b = describe(HARD, seed=seed), describe(plain, seed=seed)
        assert a.cable is not None and b.cable is not None and not b.cable.pattern
        assert a.objects == b.objects and a.lighting == b.lighting and a.cable.colour == b.cable.colour
