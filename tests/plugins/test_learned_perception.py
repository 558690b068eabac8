"""The learned rope perception's parts: dataset folder, networks, heads, training, weights (real torch)."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from manipipe.core.errors import InputError
from manipipe.core.testing.examples import example_camera
from manipipe.core.types import CameraImage, Observation
from manipipe.plugins.perception.learned.dataset import DloDataset, Frame, frame_indices, write_frame, write_header
from manipipe.plugins.perception.learned.detection import decode_peaks, endpoint_targets
from manipipe.plugins.perception.learned.endpoints import DloEndpointsPerception
from manipipe.plugins.perception.learned.networks import (
    RopeNet,
    UNet,
    endpoint_net,
    endpoint_stride,
    heads,
    segmentation_net,
)
from manipipe.plugins.perception.learned.segmentation import DloSegmentationPerception
from manipipe.plugins.perception.learned.training import (
    Augment,
    TrainingRecipe,
    background_bank,
    paste_on_background,
    prepare,
    train,
)
from manipipe.plugins.perception.learned.weights import load_weights, save_weights

SIZE = (48, 30)


def _frame(rng: np.random.Generator, size: tuple[int, int] = SIZE) -> Frame:
    """A random dark curve on a noisy light table, labelled as a render would be."""
    width, height = size
    t = np.linspace(0.0, 1.0, 30)
    start = rng.uniform([4, 4], [width / 3, height - 4])
    end = rng.uniform([2 * width / 3, 4], [width - 4, height - 4])
    bend = rng.uniform(-6.0, 6.0)
    path = start + np.outer(t, end - start) + np.outer(np.sin(np.pi * t) * bend, [0.0, 1.0])
    rgb = np.clip(rng.normal(200.0, 12.0, (height, width, 3)), 0, 255).astype(np.uint8)
    mask = np.zeros((height, width), np.uint8)
    points = np.round((path - 0.5) * 4).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(rgb, [points], False, (40, 30, 30), 3, cv2.LINE_AA, shift=2)
    cv2.polylines(mask, [points], False, 1, 3, cv2.LINE_AA, shift=2)
    return Frame(rgb=rgb, rope=mask > 0, cables=mask > 0, path=path, endpoints=path[[0, -1]],
                 meta={"engine": "drawn", "rope_width_px": 3.0})


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    directory = tmp_path_factory.mktemp("data") / "frames"
    write_header(directory, {"made_by": "test"})
    rng = np.random.default_rng(0)
    for index in range(24):
        write_frame(directory, index, _frame(rng))
    return directory


def _recipe(kind: str, **overrides: object) -> TrainingRecipe:
    size = (48, 30) if kind == "segmentation" else (48, 32)
    widths = {"segmentation": [8, 16], "endpoints": [8, 16, 24, 32], "rope": [8, 16, 24]}[kind]
    return TrainingRecipe.model_validate({"kind": kind, "dataset": "frames", "input_size": size, "widths": widths,
                                          "steps": 20, "batch_size": 4, "learning_rate": 1e-2, "log_every": 1,
                                          "checkpoint_every": 5, "threads": 1, **overrides})


def test_frames_round_trip_and_an_incomplete_frame_is_not_read(dataset: Path, tmp_path: Path) -> None:
    frames = DloDataset(dataset)
    assert len(frames) == 24
    again = _frame(np.random.default_rng(0))
    first = frames[0]
    np.testing.assert_array_equal(first.rgb, again.rgb)
    np.testing.assert_array_equal(first.rope, again.rope)
    np.testing.assert_allclose(first.endpoints, again.endpoints, atol=1e-3)
    labels = json.loads((dataset / "frames" / "000000.json").read_text())
    assert len(labels["boxes"]) == 2 and labels["meta"]["engine"] == "drawn"
    # a writer killed after the images but before the labels: the frame does not exist
    copy = tmp_path / "copy"
    write_header(copy, {})
    write_frame(copy, 0, again)
    write_frame(copy, 1, again)
    (copy / "frames" / "000001.json").unlink()
    assert frame_indices(copy) == [0] and len(DloDataset(copy)) == 1


def test_a_folder_that_is_no_dataset_is_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no dataset here"):
        DloDataset(tmp_path)
    (tmp_path / "dataset.json").write_text(json.dumps({"format": "something else", "version": 1}))
    with pytest.raises(InputError, match=r"not a manipipe\.dlo_frames dataset"):
        DloDataset(tmp_path)


def test_the_networks_give_their_outputs_at_their_strides() -> None:
    images = torch.rand(2, 3, 32, 48)
    assert segmentation_net([8, 16, 24]).eval()(images).shape == (2, 1, 32, 48)
    assert endpoint_net([8, 16, 24, 32]).eval()(images).shape == (2, 3, 8, 12)
    with pytest.raises(ValueError, match="out_stride"):
        UNet([8, 16], out_stride=4)
    rope = RopeNet([8, 16, 24]).eval()
    mask, ends = rope(images)
    assert mask.shape == (2, 1, 32, 48) and ends.shape == (2, 3, 8, 12)
    assert set(heads(rope, images)) == {"segmentation", "endpoints"} and endpoint_stride(rope) == 4
    assert set(heads(segmentation_net([8, 16]), images)) == {"segmentation"}


def test_decoding_the_targets_finds_the_end_points_to_a_fraction_of_a_pixel() -> None:
    points = np.array([[10.3, 7.9], [37.6, 22.2]])
    heat, offset, _ = endpoint_targets([points], cells=(8, 12), stride=4, sigma=1.0)
    logits = torch.logit(heat[0].clamp(1e-4, 1 - 1e-4))
    peaks = decode_peaks(torch.cat([logits, offset[0]]), stride=4, threshold=0.5, top_k=4, min_distance_px=2.0)
    assert len(peaks) == 2
    found = np.array(sorted((u, v) for u, v, _ in peaks))
    np.testing.assert_allclose(found, points, atol=1e-4)


def test_an_area_fit_averages_what_a_sampled_fit_aliases() -> None:
    from manipipe.plugins.perception.learned.training import fit_image, fit_matrix

    stripes = np.zeros((60, 96), dtype=np.uint8)
    stripes[:, ::3] = 255  # one bright column in three: at a third, a sample sees all or none of them
    matrix = fit_matrix((96, 60), (32, 20), zoom=1.0, flip_u=False, flip_v=False)
    sampled = fit_image(stripes, matrix, (32, 20), "sampled")
    averaged = fit_image(stripes, matrix, (32, 20), "area")
    assert abs(float(sampled[2:-2, 2:-2].mean()) - 85.0) > 40.0  # aliased: the stripes' phase decides what is seen
    assert abs(float(averaged[2:-2, 2:-2].mean()) - 85.0) < 3.0 and averaged[2:-2, 2:-2].std() < 3.0


def test_coverage_labels_are_the_fraction_of_each_input_pixel_the_cables_cover() -> None:
    frame = _frame(np.random.default_rng(4), size=(96, 60))
    binary = prepare(frame, (48, 30), None, None)
    area = prepare(frame, (48, 30), None, None, fit="area", mask_labels="area")
    assert binary.cover is None and area.cover is not None
    assert area.cover.min() >= 0.0 and area.cover.max() <= 1.0
    assert ((area.cover > 0.05) & (area.cover < 0.95)).any()  # the edges are partly covered
    np.testing.assert_array_equal(area.cables, area.cover >= 0.5)
    assert abs(float(area.cover.sum()) * 4.0 - float(frame.cables.sum())) < 0.1 * frame.cables.sum()  # area kept
    np.testing.assert_allclose(area.endpoints, binary.endpoints)


def test_prepare_maps_the_end_points_with_the_image() -> None:
    frame = _frame(np.random.default_rng(4), size=(96, 60))
    sample = prepare(frame, (48, 30), None, None)
    for u, v in sample.endpoints:  # the curve's end lies on the scaled mask
        row, col = int(v), int(u)
        assert sample.cables[max(0, row - 1):row + 2, max(0, col - 1):col + 2].any()
    np.testing.assert_allclose(sample.endpoints, frame.endpoints / 2.0, atol=1e-9)


def test_every_cable_ends_are_taught_only_when_the_recipe_asks_and_the_data_has_them(dataset: Path,
                                                                                   tmp_path: Path) -> None:
    import dataclasses
    import json

    frame = _frame(np.random.default_rng(4), size=(96, 60))
    other = np.array([[10.0, 50.0], [80.0, 12.0]])
    labelled = dataclasses.replace(frame, other_ends=other)
    assert len(prepare(labelled, (48, 30), None, None).endpoints) == 2  # the rope's own ends by default
    every = prepare(labelled, (48, 30), None, None, ends="every_cable").endpoints
    np.testing.assert_allclose(every, np.vstack([frame.endpoints, other]) / 2.0, atol=1e-9)
    old = tmp_path / "frames"
    write_header(old, {})
    write_frame(old, 0, frame)
    (old / "dataset.json").write_text(json.dumps({**json.loads((old / "dataset.json").read_text()), "version": 1}))
    with pytest.raises(InputError, match=r"version-1 dataset lacks; label them with `manipipe perception-data"):
        train(_recipe("rope", ends="every_cable"), base=tmp_path, out=tmp_path / "run", progress=False)


def test_pasting_keeps_the_cables_and_puts_another_world_around_them() -> None:
    rgb = np.full((60, 96, 3), 120, dtype=np.uint8)
    cables = np.zeros((60, 96), dtype=bool)
    cables[28:33, 10:86] = True
    rgb[cables] = (20, 30, 200)
    first, again, other = (background_bank(Augment(backgrounds=2), (96, 60), seed) for seed in (3, 3, 4))
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True)) and len(first) == 2
    assert not np.array_equal(first[0], other[0]) and first[0].shape[:2] == (96, 96)
    out = paste_on_background(rgb, cables, first[0], np.random.default_rng(0))
    assert np.array_equal(out[cables], rgb[cables])
    far = cv2.dilate(cables.astype(np.uint8), np.ones((5, 5), np.uint8)) == 0
    assert (out[far] != 120).any(axis=1).mean() > 0.9  # the old table is gone around the cables
    assert background_bank(Augment(background=0.0), (96, 60), 3) == []


def test_a_training_crop_is_a_window_of_the_fitted_image_with_its_labels() -> None:
    frame = _frame(np.random.default_rng(5), size=(96, 60))
    whole = prepare(frame, (96, 60), None, None)
    rng = np.random.default_rng(1)
    crop = prepare(frame, (96, 60), None, rng, crop=(48, 32))
    assert crop.rgb.shape == (32, 48, 3) and crop.cables.shape == (32, 48)
    again = np.random.default_rng(1)
    left, top = int(again.integers(0, 49)), int(again.integers(0, 29))
    np.testing.assert_array_equal(crop.rgb, whole.rgb[top:top + 32, left:left + 48])
    np.testing.assert_allclose(crop.endpoints, whole.endpoints - [left, top])


@pytest.mark.parametrize("kind", ["segmentation", "endpoints", "rope"])
def test_twenty_steps_reduce_the_loss(dataset: Path, tmp_path: Path, kind: str) -> None:
    summary = train(_recipe(kind), base=dataset.parent, out=tmp_path / "run", progress=False)
    losses = [row["loss"] for row in map(json.loads, (tmp_path / "run" / "metrics.jsonl").read_text().splitlines())]
    assert len(losses) == 20
    assert np.mean(losses[-5:]) < 0.8 * np.mean(losses[:5])
    assert summary["finished"] and summary["held_out_frames"] == 2
    loaded = load_weights(tmp_path / "run" / "weights.ckpt", kind=kind)
    assert loaded.input_size == _recipe(kind).input_size and loaded.training["steps"] == 20
    scored = {"segmentation": {"mask_iou"}, "endpoints": {"endpoint_error_px"},
              "rope": {"mask_iou", "endpoint_error_px"}}[kind]
    assert {key for key in summary["held_out"] if not key.endswith("_median")} == scored


def test_a_recipe_with_an_area_fit_and_coverage_labels_trains_and_its_weights_run_with_that_fit(
        dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from manipipe.plugins.perception.learned import inference

    recipe = _recipe("segmentation", fit="area", mask_labels="area")
    summary = train(recipe, base=dataset.parent, out=tmp_path / "run", progress=False)
    losses = [row["loss"] for row in map(json.loads, (tmp_path / "run" / "metrics.jsonl").read_text().splitlines())]
    assert np.mean(losses[-5:]) < 0.8 * np.mean(losses[:5]) and "mask_iou" in summary["held_out"]
    seen: list[str] = []
    original = inference.fit_image
    monkeypatch.setattr(inference, "fit_image", lambda *a, **k: seen.append(a[3]) or original(*a, **k))
    segmenter = DloSegmentationPerception({"weights": str(tmp_path / "run" / "weights.ckpt")})
    segmenter.perceive(_observation(_frame(np.random.default_rng(5))), rng=np.random.default_rng(0))
    assert seen == ["area"]  # the weights say how their inputs were fitted


def test_a_run_stopped_midway_and_resumed_ends_with_the_same_weights(dataset: Path, tmp_path: Path) -> None:
    recipe = _recipe("segmentation", steps=10)
    train(recipe, base=dataset.parent, out=tmp_path / "straight", progress=False)
    stopped = train(recipe, base=dataset.parent, out=tmp_path / "resumed", progress=False, stop_after=5)
    assert not stopped["finished"] and not (tmp_path / "resumed" / "weights.ckpt").exists()
    train(recipe, base=dataset.parent, out=tmp_path / "resumed", progress=False, resume=True)
    a = load_weights(tmp_path / "straight" / "weights.ckpt", kind="segmentation").network.state_dict()
    b = load_weights(tmp_path / "resumed" / "weights.ckpt", kind="segmentation").network.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(InputError, match="written by another recipe"):
        train(_recipe("segmentation", steps=12), base=dataset.parent, out=tmp_path / "resumed", progress=False,
              resume=True)


def test_a_recipe_with_init_starts_from_those_weights_and_refuses_ones_that_do_not_fit(
        dataset: Path, tmp_path: Path, cli, problem_line: str) -> None:
    import re

    first = train(_recipe("segmentation", steps=10), base=dataset.parent, out=tmp_path / "first", progress=False)
    assert first["finished"]
    start = tmp_path / "first" / "weights.ckpt"
    recipe = _recipe("segmentation", steps=1, init=str(start), learning_rate=1e-12)
    summary = train(recipe, base=dataset.parent, out=tmp_path / "second", progress=False)
    a = load_weights(start, kind="segmentation").network.state_dict()
    b = load_weights(tmp_path / "second" / "weights.ckpt", kind="segmentation")
    # one step at a vanishing rate leaves the weights where init put them, not at a random start
    assert all(torch.allclose(a[k].float(), v.float(), atol=1e-6) for k, v in b.network.state_dict().items()
               if k.endswith("weight"))
    assert b.training["init"]["path"] == str(start) and b.training["init"]["training"]["steps"] == 10
    assert summary["finished"]
    wider = _recipe("segmentation", steps=1, init=str(start), widths=[16, 32])
    with pytest.raises(InputError, match=r"^init: .*weights of widths \[8, 16\], the recipe trains widths \[16, 32\]"):
        train(wider, base=dataset.parent, out=tmp_path / "third", progress=False)
    shipped = _recipe("rope", steps=1, init="shipped", widths=[8, 16, 24])
    with pytest.raises(InputError, match=r"^init: .*rope\.ckpt: weights of widths \[16, 32, 64, 96\], the recipe "
                                         r"trains widths \[8, 16, 24\]"):
        train(shipped, base=dataset.parent, out=tmp_path / "fifth", progress=False)
    recipe_file = dataset.parent / "init_recipe.yaml"
    recipe_file.write_text(f"kind: segmentation\ndataset: {dataset}\ninit: {dataset / 'dataset.json'}\n")
    code, _, err = cli("perception-train", str(recipe_file), "--out", str(tmp_path / "fourth"))
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and re.match(problem_line, lines[0]) and ":3:" in lines[0], err
    assert "init" in lines[0] and "not a weights file" in lines[0]
    assert not (tmp_path / "fourth").exists()


def test_bad_weights_files_are_one_clear_line(tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.ckpt"
    garbage.write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match=r"garbage\.ckpt: not a weights file: the file is truncated or corrupt"):
        load_weights(garbage, kind="segmentation")
    network = segmentation_net([8, 16])
    path = save_weights(tmp_path / "seg.ckpt", network, kind="segmentation", input_size=(48, 30), recipe={},
                        training={})
    with pytest.raises(InputError, match="holds segmentation weights, this component needs endpoints weights"):
        load_weights(path, kind="endpoints")
    state = network.state_dict()
    state.pop(next(iter(state)))
    from manipipe.core.checkpoints import write_checkpoint

    write_checkpoint(tmp_path / "short.ckpt", {"kind": "segmentation", "widths": [8, 16], "input_size": [48, 30],
                                               "state": state})
    with pytest.raises(InputError, match="the weights do not fit the network"):
        load_weights(tmp_path / "short.ckpt", kind="segmentation")


def test_recipes_refuse_input_sizes_the_network_cannot_take() -> None:
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="must be multiples of 8"):
        TrainingRecipe.model_validate({"kind": "segmentation", "dataset": "d", "input_size": [50, 30],
                                       "widths": [8, 16, 24, 32]})


def test_the_train_command_runs_a_recipe_and_refuses_a_bad_one(dataset: Path, cli, problem_line: str) -> None:
    import re

    recipe = dataset.parent / "recipe.yaml"
    recipe.write_text(f"kind: endpoints\ndataset: {dataset}\ninput_size: [48, 32]\ncrop_size: [32, 24]\n"
                      "widths: [8, 16, 24, 32]\nsteps: 4\nbatch_size: 2\nthreads: 1\n")
    out = dataset.parent / "cli_run"
    code, stdout, err = cli("perception-train", str(recipe), "--out", str(out))
    assert code == 0, err
    assert f"weights: {out / 'weights.ckpt'}" in stdout and "endpoint_error_px" in stdout
    assert load_weights(out / "weights.ckpt", kind="endpoints").training["steps"] == 4
    recipe.write_text("kind: endpoint\ndataset: frames\n")
    code, _, err = cli("perception-train", str(recipe), "--out", str(out))
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and re.match(problem_line, lines[0]) and ":1:" in lines[0]
    assert "'segmentation'" in lines[0] and "'endpoints'" in lines[0]


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The three networks trained for 120 steps on 40 drawn 96x60 frames (a few seconds each on one core)."""
    directory = tmp_path_factory.mktemp("trained") / "frames"
    write_header(directory, {})
    rng = np.random.default_rng(0)
    for index in range(40):
        write_frame(directory, index, _frame(rng, size=(96, 60)))
    weights = {}
    for kind, widths in (("segmentation", [8, 16, 32]), ("endpoints", [8, 16, 24, 32]), ("rope", [8, 16, 32])):
        recipe = TrainingRecipe.model_validate({"kind": kind, "dataset": "frames", "input_size": (96, 64),
                                                "widths": widths, "steps": 120, "batch_size": 4,
                                                "learning_rate": 3e-3, "threads": 1})
        train(recipe, base=directory.parent, out=directory.parent / kind, progress=False)
        weights[kind] = directory.parent / kind / "weights.ckpt"
    return weights


def _observation(frame: Frame) -> Observation:
    height, width = frame.rgb.shape[:2]
    return Observation(images={"top": CameraImage(rgb=frame.rgb, camera=example_camera(width, height))})


def test_the_trained_segmenter_finds_an_unseen_rope_and_its_path(trained: dict[str, Path]) -> None:
    frame = _frame(np.random.default_rng(99), size=(96, 60))
    percept = DloSegmentationPerception({"weights": str(trained["segmentation"])}).perceive(
        _observation(frame), rng=np.random.default_rng(0))
    assert percept.found, percept.reason
    assert percept.mask is not None and percept.path is not None
    assert (percept.mask & frame.rope).sum() / (percept.mask | frame.rope).sum() > 0.6
    ends = np.array([percept.path[0], percept.path[-1]])
    error = min(np.linalg.norm(ends - frame.endpoints, axis=1).sum(),
                np.linalg.norm(ends[::-1] - frame.endpoints, axis=1).sum()) / 2
    assert error < 4.0


def test_the_trained_detector_finds_both_ends_of_an_unseen_rope(trained: dict[str, Path]) -> None:
    frame = _frame(np.random.default_rng(98), size=(96, 60))
    detector = DloEndpointsPerception({"weights": str(trained["endpoints"]), "min_distance_px": 4.0})
    percept = detector.perceive(_observation(frame), rng=np.random.default_rng(0))
    assert percept.found, percept.reason
    assert percept.path is not None and percept.mask is not None and percept.path.shape == (2, 2)
    truth = sorted(frame.endpoints.tolist(), key=lambda p: (p[1], p[0]))
    assert np.abs(percept.path - np.array(truth)).max() < 3.0
    assert percept.mask[int(percept.path[0][1]), int(percept.path[0][0])]
    blank = np.full((60, 96, 3), 200, np.uint8)
    nothing = detector.perceive(Observation(images={"top": CameraImage(rgb=blank, camera=example_camera(96, 60))}),
                                rng=np.random.default_rng(0))
    assert not nothing.found and "end point(s) above the score threshold" in nothing.reason


def test_a_missing_or_wrong_weights_file_is_one_clear_line(trained: dict[str, Path], tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no segmentation weights here"):
        DloSegmentationPerception({"weights": str(tmp_path / "none.ckpt")})
    with pytest.raises(InputError, match="holds endpoints weights, this component needs segmentation weights"):
        DloSegmentationPerception({"weights": str(trained["endpoints"])})


def test_ariadne_walks_the_learned_mask_between_the_detected_end_points(trained: dict[str, Path]) -> None:
    from scipy.spatial import cKDTree

    from manipipe.plugins.perception.ariadne.perception import AriadnePerception

    frame = _frame(np.random.default_rng(97), size=(96, 60))
    ariadne = AriadnePerception({"mask": "learned", "endpoints": "detector",
                                 "segmentation": {"weights": str(trained["segmentation"])},
                                 "detector": {"weights": str(trained["endpoints"]), "min_distance_px": 4.0}})
    percept = ariadne.perceive(_observation(frame), rng=np.random.default_rng(0))
    assert percept.found, percept.reason
    assert percept.path is not None
    dense = np.vstack([np.linspace(a, b, 10, endpoint=False) for a, b in itertools.pairwise(frame.path)])
    assert float(cKDTree(dense).query(percept.path)[0].mean()) < 2.0


def test_the_inference_copy_computes_what_the_trained_network_computes(trained: dict[str, Path]) -> None:
    import torch

    from manipipe.plugins.perception.learned.networks import heads
    from manipipe.plugins.perception.learned.weights import load_weights

    loaded = load_weights(trained["rope"], kind=None)
    folded = loaded.inference_network
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in folded.modules())  # folded into the convolutions
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in loaded.network.modules())  # the original is untouched
    image = torch.rand(2, 3, loaded.input_size[1], loaded.input_size[0], generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        expected = heads(loaded.network.eval(), image)
        got = heads(folded, image.contiguous(memory_format=torch.channels_last))
    for name, value in expected.items():
        assert torch.allclose(got[name], value, atol=1e-4, rtol=1e-4), name


def test_one_rope_network_serves_the_segmenter_and_the_detector_in_one_pass(trained: dict[str, Path]) -> None:
    from manipipe.plugins.perception.ariadne.perception import AriadnePerception

    frame = _frame(np.random.default_rng(96), size=(96, 60))
    weights = str(trained["rope"])
    segmenter = DloSegmentationPerception({"weights": weights})
    detector = DloEndpointsPerception({"weights": weights, "min_distance_px": 4.0})
    assert segmenter.weights is detector.weights and segmenter.weights.kind == "rope"  # read once, shared
    seen = _observation(frame)
    mask = segmenter.perceive(seen, rng=np.random.default_rng(0))
    assert mask.found and mask.mask is not None
    assert (mask.mask & frame.rope).sum() / (mask.mask | frame.rope).sum() > 0.5
    calls = []
    handle = segmenter.weights.inference_network.register_forward_hook(lambda *_: calls.append(1))
    try:
        ends = detector.perceive(seen, rng=np.random.default_rng(0))  # the same image: the pass is reused
        assert calls == []
        assert ends.found and ends.path is not None
        truth = np.array(sorted(frame.endpoints.tolist(), key=lambda p: (p[1], p[0])))
        assert np.abs(ends.path - truth).max() < 4.0
        ariadne = AriadnePerception({"mask": "learned", "endpoints": "detector", "segmentation": {"weights": weights},
                                     "detector": {"weights": weights, "min_distance_px": 4.0}})
        other = _frame(np.random.default_rng(95), size=(96, 60))
        assert ariadne.perceive(_observation(other), rng=np.random.default_rng(0)).found
        assert calls == [1]  # a new image: one pass for the mask and the end points
    finally:
        handle.remove()


def test_the_shipped_recipe_runs_and_the_shipped_weights_load_and_find_a_rope(dataset: Path, tmp_path: Path) -> None:
    from manipipe.core.spec import load_model_file
    from manipipe.plugins.perception.learned.inference import SHIPPED

    small = [f"dataset={dataset}", "steps=3", "batch_size=2", "log_every=1"]
    first = train(load_model_file(SHIPPED / "rope_base.yaml", TrainingRecipe, overrides=small), base=tmp_path,
                  out=tmp_path / "runs" / "rope_base", progress=False)
    assert first["finished"]
    # the second stage starts from the first stage's weights where the README's commands put them
    summary = train(load_model_file(SHIPPED / "rope.yaml", TrainingRecipe, overrides=small), base=tmp_path,
                    out=tmp_path / "run", progress=False)
    assert summary["finished"] and {"mask_iou", "endpoint_error_px"} <= set(summary["held_out"])
    shipped = load_weights(SHIPPED / "rope.ckpt", kind="rope")
    # the recipe the weights were trained with, read with today's fields (a field added since takes its default,
    # which keeps the old behaviour), is the shipped YAML's, and it started from the first stage run to its end
    stored = TrainingRecipe.model_validate(shipped.recipe).model_dump(mode="json")
    assert stored == load_model_file(SHIPPED / "rope.yaml", TrainingRecipe).model_dump(mode="json")
    assert shipped.training["steps"] == shipped.recipe["steps"]  # the recipe run to its end made these weights
    base = load_model_file(SHIPPED / "rope_base.yaml", TrainingRecipe)
    assert shipped.training["init"]["path"] == stored["init"] == "runs/rope_base/weights.ckpt"
    assert shipped.training["init"]["training"]["steps"] == base.steps
    frame = _frame(np.random.default_rng(94), size=(288, 180))  # a dark 3 px rope: the plainest look there is
    percept = DloSegmentationPerception({}).perceive(_observation(frame), rng=np.random.default_rng(0))
    assert percept.found, percept.reason
    assert percept.mask is not None and (percept.mask & frame.rope).sum() / frame.rope.sum() > 0.5
