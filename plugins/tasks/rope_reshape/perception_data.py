"""``manipipe perception-data SPEC --out DIR``: rope renders that label themselves, for the learned perception.

The DLO paper labelled its YOLO training images with a tool that propagates a first frame's
boxes through a video; a simulator labels every render exactly. Each frame is one fresh rope
scene on one engine (the spec's simulators in turn) under domain randomisation: the appearance
(plain, textured, cluttered or hard: any rope and table colours, other cables, moved lights),
the rope's length and thickness, the camera's height, centre and tilt, shadows on or off, a few random pick-and-drops
(so the rope also lies crossed over itself), then sensor effects on the image (blur, noise,
JPEG). Its labels: the rope's mask, every cable's mask (the rope and the other cables), the
rope's vertices projected in rope order, its two end points with boxes, and the other cables'
end points (an end-point detector of every cable, the walk then picks the rope).

Frame ``i`` is drawn from ``numpy.random.default_rng([seed, i])`` alone, so the dataset does not
depend on how often it was interrupted: a run continued with ``--resume`` (or the same command
again) writes only the frames still missing, identical to an uninterrupted run's. The folder is
the format of :mod:`manipipe.plugins.perception.learned.dataset`. ``--workers N`` renders frames in
N processes (each its own engines); the frames are the same whatever N.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from .scene_config import RopeOnTableConfig

__all__ = ["PerceptionDataSpec", "Randomise", "Sensor", "configure", "generate", "run"]

Look = Literal["plain", "textured", "cluttered", "hard"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Randomise(_Strict):
    """What changes from frame to frame (uniform ranges ``[low, high]``)."""

    appearances: list[Look] = Field(default=["plain", "textured", "cluttered", "hard"], min_length=1,
                                    description="The looks drawn from, uniformly.")
    camera_distance: tuple[float, float] = Field(default=(0.7, 0.9), description="Camera height over the table (m).")
    look_at_jitter: float = Field(default=0.03, ge=0.0, le=0.5, description="Image centre shift on the table (m).")
    camera_tilt_deg: tuple[float, float] = Field(default=(0.0, 6.0),
                                                 description="Camera tilt off the vertical (deg), any direction.")
    rope_length: tuple[float, float] = Field(default=(0.35, 0.6), description="Rope length (m).")
    rope_radius: tuple[float, float] = Field(
        default=(0.003, 0.008), description="Rope radius (m), at most 0.45 of a segment (what the engines can build).")
    drops: tuple[int, int] = Field(default=(0, 2), description="Random pick-and-drops before the frame is taken.")
    shadows: float = Field(default=0.3, ge=0.0, le=1.0,
                           description="Probability that the light casts shadows (3-4x slower renders on a CPU).")

    @model_validator(mode="after")
    def _ordered(self) -> Randomise:
        for name in ("camera_distance", "camera_tilt_deg", "rope_length", "rope_radius", "drops"):
            low, high = getattr(self, name)
            if not 0 <= low <= high:
                raise ValueError(f"{name}: need 0 <= low <= high, got [{low}, {high}]")
        return self


class Sensor(_Strict):
    """Camera effects applied to each rendered image."""

    blur: float = Field(default=0.3, ge=0.0, le=1.0, description="Probability of a Gaussian blur (sigma 0.5-1.5 px).")
    noise: tuple[float, float] = Field(default=(0.0, 6.0), description="Gaussian noise std range (8-bit levels).")
    jpeg: float = Field(default=0.5, ge=0.0, le=1.0, description="Probability of JPEG compression.")
    jpeg_quality: tuple[int, int] = Field(default=(40, 95), description="JPEG quality range.")


class PerceptionDataSpec(_Strict):
    """The dataset ``manipipe perception-data`` writes."""

    frames: int = Field(default=200, ge=1, le=1_000_000)
    seed: int = Field(default=0, ge=0)
    simulators: list[Literal["mujoco", "pybullet"]] = Field(default=["mujoco", "pybullet"], min_length=1,
                                                           description="Engines, used in turn frame by frame.")
    scene: RopeOnTableConfig = Field(default_factory=RopeOnTableConfig,
                                     description="The rope task's scene params every frame starts from.")
    randomise: Randomise = Field(default_factory=Randomise)
    sensor: Sensor = Field(default_factory=Sensor)


def configure(parser: argparse.ArgumentParser) -> None:
    """The command's arguments."""
    parser.add_argument("spec", metavar="SPEC", help="the data spec (YAML; see examples/perception/data.yaml)")
    parser.add_argument("--out", type=Path, required=True, help="the dataset folder (continued when it exists)")
    parser.add_argument("-o", dest="overrides", action="append", default=[], metavar="dotted.key=value",
                        help="set a value of the data spec, as in it: -o frames=50, -o "
                        "'randomise.appearances=[plain]' (YAML values; nested keys dotted); repeatable")
    parser.add_argument("--workers", type=_workers, default=1, metavar="N",
                        help="render in N processes (default 1); the frames do not depend on N")


def _workers(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= 64:
        raise argparse.ArgumentTypeError(f"--workers takes a whole number from 1 to 64, got {text!r}")
    return value


def run(args: argparse.Namespace) -> int:
    """Write the dataset; prints its folder (and, when interrupted, the command that continues it).

    Raises:
        InputError: a bad data spec, or an ``--out`` that cannot take the dataset (checked before any frame).
    """
    import shlex

    from manipipe.core.rundir import check_output_directory
    from manipipe.core.spec import load_model_file

    spec = load_model_file(args.spec, PerceptionDataSpec, overrides=args.overrides)
    check_output_directory(args.out, option="--out", what="the dataset")
    try:
        written = generate(spec, args.out, workers=args.workers)
    except KeyboardInterrupt:
        from manipipe.plugins.perception.learned.dataset import frame_indices

        done = len(frame_indices(args.out)) if (args.out / "dataset.json").is_file() else 0
        words = ["manipipe", "perception-data", args.spec, "--out", str(args.out),
                 *[w for o in args.overrides for w in ("-o", o)],
                 *(["--workers", str(args.workers)] if args.workers != 1 else [])]
        print(f"manipipe: interrupted; {done} of {spec.frames} frames are kept in {args.out}; continue with (the "
              f"same command: only the missing frames are rendered): {' '.join(shlex.quote(w) for w in words)}",
              file=sys.stderr, flush=True)
        return 130
    print(f"dataset: {args.out} ({spec.frames} frames, {written} written now)")
    return 0


def _frame_config(spec: PerceptionDataSpec, rng: np.random.Generator) -> RopeOnTableConfig:
    """The scene params of one frame: the spec's scene with this frame's draws."""
    draw = spec.randomise
    base = spec.scene.model_dump(mode="json")
    look = draw.appearances[int(rng.integers(len(draw.appearances)))]
    length = float(rng.uniform(*draw.rope_length))
    segment = length / spec.scene.rope.segments
    low, high = draw.rope_radius
    radius = float(rng.uniform(min(low, 0.45 * segment), min(high, 0.45 * segment)))
    look_at = np.asarray(spec.scene.camera.look_at) + rng.uniform(-draw.look_at_jitter, draw.look_at_jitter, 2)
    base["appearance"] = {**base["appearance"], "table": look}
    base["rope"] = {**base["rope"], "length": length, "radius": radius}
    base["camera"] = {**base["camera"], "distance": float(rng.uniform(*draw.camera_distance)),
                      "look_at": [float(look_at[0]), float(look_at[1])]}
    base["camera"]["tilt_deg"] = float(rng.uniform(*draw.camera_tilt_deg))
    base["camera"]["tilt_azimuth_deg"] = float(rng.uniform(-180.0, 180.0))
    base["lighting"] = {**base["lighting"], "shadows": bool(rng.random() < draw.shadows)}
    return RopeOnTableConfig.model_validate(base)


def _sensor(rgb: np.ndarray, sensor: Sensor, rng: np.random.Generator) -> np.ndarray:
    from manipipe.plugins.perception.learned.training import camera_effects

    return camera_effects(rgb, rng, blur=sensor.blur, noise=sensor.noise, jpeg=sensor.jpeg,
                          quality=sensor.jpeg_quality)


def _drops(live: Any, config: RopeOnTableConfig, count: int, rng: np.random.Generator) -> None:
    """``count`` random pick-and-drops of the rope (a random vertex to a random point of the workspace)."""
    from manipipe.core.components.primitives import DropPrimitive, PickPrimitive
    from manipipe.core.types import Pose

    from .scene import workspace_box

    lo, hi = workspace_box(config)
    z = config.table.height
    pick, drop = PickPrimitive({}), DropPrimitive({})
    for _ in range(count):
        vertices = live.observe().ground_truth.cable_vertices
        k = int(rng.integers(len(vertices)))
        target = rng.uniform(lo, hi)
        grasp = pick.execute(robot=live.robot, target=Pose.from_xyz_yaw(vertices[k][0], vertices[k][1], z))
        if grasp.success:
            drop.execute(robot=live.robot, target=Pose.from_xyz_yaw(float(target[0]), float(target[1]), z))
        live.robot.go_home()
        live.settle(max_time=config.settle.max_time)


def _frame_scene(spec: PerceptionDataSpec, index: int) -> tuple[np.random.Generator, str, RopeOnTableConfig, int, Any]:
    """Frame ``index``'s generator (after the scene draws), engine, scene params, scene seed and description."""
    from .scene import describe

    rng = np.random.default_rng([spec.seed, index])
    engine = spec.simulators[index % len(spec.simulators)]
    config = _frame_config(spec, rng)
    scene_seed = int(rng.integers(2**31 - 1))
    return rng, engine, config, scene_seed, describe(config, seed=scene_seed)


def other_cable_ends(description: Any) -> np.ndarray:
    """``(2k, 2)`` pixels ``(u, v)`` of the other cables' end points in the description's camera image.

    The other cables are visual-only and never move, so the description alone gives them (a frame
    written before they were labelled is labelled again without rendering it: :func:`generate`).
    """
    from .scene import distractor_cable_ends

    ends = distractor_cable_ends(description)
    if len(ends) == 0:
        return np.zeros((0, 2), dtype=np.float64)
    camera = description.camera.model(table_height=description.surface.height)
    return np.asarray(camera.project(ends), dtype=np.float64)


def render_frame(spec: PerceptionDataSpec, index: int, simulators: Mapping[str, Any]) -> Any:
    """Frame ``index`` of ``spec``: a fresh scene on its engine, drops, a render, its labels."""
    from manipipe.plugins.perception.learned.dataset import Frame

    rng, engine, config, scene_seed, description = _frame_scene(spec, index)
    live = simulators[engine].create_scene(description, seed=scene_seed)
    try:
        live.reset(seed=scene_seed)
        _drops(live, config, int(rng.integers(spec.randomise.drops[0], spec.randomise.drops[1] + 1)), rng)
        observation = live.observe()
    finally:
        live.close()
    truth = observation.ground_truth
    frame = observation.image()
    path = frame.camera.project(truth.cable_vertices)
    rope = np.asarray(truth.cable_mask, dtype=bool)
    cables = rope | np.asarray(truth.object_masks.get("cable", np.zeros_like(rope)), dtype=bool)
    camera = config.camera
    width_px = 2.0 * config.rope.radius * frame.camera.fy / camera.distance
    meta = {"engine": engine, "appearance": config.appearance.table, "scene_seed": scene_seed, "index": index,
            "rope_colour": list(description.cable.colour) if description.cable is not None else None,
            "rope_pattern": [list(c) for c in description.cable.pattern] if description.cable is not None else [],
            "rope_length": config.rope.length, "rope_radius": config.rope.radius, "camera_distance": camera.distance,
            "rope_width_px": round(width_px, 3)}
    return Frame(rgb=_sensor(frame.rgb, spec.sensor, rng), rope=rope, cables=cables, path=path,
                 endpoints=path[[0, -1]], other_ends=other_cable_ends(description), meta=meta)


def generate(spec: PerceptionDataSpec, out: Path, *, progress: bool = True, workers: int = 1) -> int:
    """Write the frames of ``spec`` still missing in ``out`` (in ``workers`` processes); returns how many were written.

    Raises:
        InputError: ``out`` holds a dataset written from another spec.
    """
    from manipipe.core.errors import InputError
    from manipipe.plugins.perception.learned.dataset import frame_indices, write_header

    header = out / "dataset.json"
    made = {"made_by": "manipipe perception-data", "spec": spec.model_dump(mode="json")}
    if header.is_file():
        try:
            earlier = json.loads(header.read_text()).get("spec")
        except ValueError:
            earlier = None
        if earlier != made["spec"]:
            raise InputError(f"{header}: written from another data spec; use a new --out or the same spec")
    else:
        write_header(out, made)
    done = set(frame_indices(out))
    _label_other_ends(spec, out, sorted(done), progress=progress)
    todo = [i for i in range(spec.frames) if i not in done]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=spec.frames, initial=spec.frames - len(todo), desc="perception data", unit="frame",
                   file=sys.stderr, dynamic_ncols=True, mininterval=0.5)
    try:
        if workers <= 1 or len(todo) <= 1:
            _write_frames(spec, out, todo, bar)
        else:
            _write_frames_in_processes(spec, out, todo, workers, bar)
    finally:
        if bar is not None:
            bar.close()
    return len(todo)


def _label_other_ends(spec: PerceptionDataSpec, out: Path, indices: list[int], *, progress: bool) -> None:
    """Add the other cables' end points to frames written before they were labelled (no render needed)."""
    from manipipe.plugins.perception.learned.dataset import (
        DATASET_VERSION,
        add_other_ends,
        lacks_other_ends,
        write_header,
    )

    missing = [index for index in indices if lacks_other_ends(out, index)]
    bar = None
    if progress and missing:
        from tqdm import tqdm

        bar = tqdm(total=len(missing), desc="label other cables' ends", unit="frame", file=sys.stderr,
                   dynamic_ncols=True, mininterval=0.5)
    for index in missing:
        add_other_ends(out, index, other_cable_ends(_frame_scene(spec, index)[4]))
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    if missing or json.loads((out / "dataset.json").read_text()).get("version") != DATASET_VERSION:
        write_header(out, {"made_by": "manipipe perception-data", "spec": spec.model_dump(mode="json")})


def _write_frames(spec: PerceptionDataSpec, out: Path, indices: list[int], bar: Any) -> None:
    from manipipe.plugins.perception.learned.dataset import write_frame

    simulators = _engines(spec)
    try:
        for index in indices:
            write_frame(out, index, render_frame(spec, index, simulators))
            if bar is not None:
                bar.update(1)
    finally:
        for simulator in simulators.values():
            simulator.close()


_WORKER: dict[str, Any] = {}
"""A worker process's spec, folder and engines (built once per process)."""


def _engines(spec: PerceptionDataSpec) -> dict[str, Any]:
    """One simulator of each engine the spec names."""
    from manipipe.registry import get_registry

    registry = get_registry()
    return {name: registry.build("simulator", name, {}) for name in dict.fromkeys(spec.simulators)}


def _start_worker(spec_json: dict[str, Any], out: str) -> None:
    spec = PerceptionDataSpec.model_validate(spec_json)
    _WORKER.update(spec=spec, out=Path(out), simulators=_engines(spec))


def _render_and_write(index: int) -> int:
    from manipipe.plugins.perception.learned.dataset import write_frame

    write_frame(_WORKER["out"], index, render_frame(_WORKER["spec"], index, _WORKER["simulators"]))
    return index


def _write_frames_in_processes(spec: PerceptionDataSpec, out: Path, indices: list[int], workers: int,
                               bar: Any) -> None:
    """Render ``indices`` in ``workers`` spawned processes (fresh interpreters: no engine state is forked)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_start_worker,
                             initargs=(spec.model_dump(mode="json"), str(out))) as pool:
        for future in as_completed([pool.submit(_render_and_write, index) for index in indices]):
            future.result()
            if bar is not None:
                bar.update(1)
