"""Training the rope segmenter and the end-point detector (apart, or as one two-headed network) on renders.

A recipe (YAML, :class:`TrainingRecipe`) names the dataset folder, the network and the
optimisation; ``train`` runs it with a progress bar, checkpoints atomically every
``checkpoint_every`` steps into ``OUT/checkpoints/training.ckpt`` (network, optimiser, step, the
batch generator's state and the loss log) and continues from there with ``resume``: a run killed
at any step and resumed gives the same weights as one never stopped. At the end it writes
``OUT/weights.ckpt`` (see :mod:`~manipipe.plugins.perception.learned.weights`), ``OUT/metrics.jsonl``
(the loss every ``log_every`` steps) and ``OUT/summary.json`` (the held-out scores).

Every ``held_out_every``-th frame of the dataset is held out of training and scored at the end:
mask IoU against the cable mask (segmentation) and/or the end-point error in pixels of the frame
(endpoints), both at the network's input scale mapped back to the frame. A ``rope`` recipe trains
:class:`~.networks.RopeNet` on the sum of both losses (the end-point loss weighted by
``endpoint_weight``) and scores both.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import torch
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from manipipe.core.checkpoints import from_safe, read_checkpoint, to_safe, write_checkpoint
from manipipe.core.errors import InputError

from .config import weights_file_problem
from .dataset import DloDataset, Frame
from .detection import decode_peaks, endpoint_loss, endpoint_targets
from .networks import RopeNetwork, endpoint_stride, heads
from .weights import LoadedWeights, build_network, load_weights, save_weights

__all__ = ["CHECKPOINT", "Augment", "TrainingInterrupted", "TrainingRecipe", "background_bank", "camera_effects",
           "fit_image", "fit_matrix", "opencv_matrix", "paste_on_background", "prepare", "score", "train",
           "warp_points"]

CHECKPOINT = Path("checkpoints") / "training.ckpt"
"""Where a training run folder keeps its checkpoint."""


class TrainingInterrupted(KeyboardInterrupt):
    """Training stopped by Ctrl-C; ``step`` is the step of the checkpoint it kept (0: none)."""

    def __init__(self, step: int) -> None:
        super().__init__(f"interrupted; checkpoint at step {step}")
        self.step = step


class Augment(BaseModel):
    """Training-time augmentation on top of the renders' own randomisation (geometry, then colour, then sensor)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    flip: bool = Field(default=True, description="Random horizontal and vertical flips.")
    scale: tuple[float, float] = Field(default=(0.8, 1.25), description="Random zoom range around the frame's centre.")
    colour: float = Field(default=0.2, ge=0.0, le=1.0, description="Per-channel gain and offset jitter (fraction).")
    hue_deg: float = Field(default=20.0, ge=0.0, le=180.0, description="Random hue rotation range (+/- degrees).")
    blur: float = Field(default=0.3, ge=0.0, le=1.0, description="Probability of a Gaussian blur.")
    noise: float = Field(default=4.0, ge=0.0, le=50.0, description="Gaussian pixel noise (8-bit levels).")
    jpeg: tuple[int, int] = Field(default=(40, 95), description="JPEG quality range (re-encoded half the time).")
    background: float = Field(
        default=0.3, ge=0.0, le=1.0, description="Probability that everything but the cables is replaced by a "
        "photograph-like background (cut and paste onto another world: no one table is learned as the background).")
    backgrounds: int = Field(default=32, ge=1, le=1024,
                             description="Backgrounds drawn once per training (from the recipe's seed) to paste on.")


class TrainingRecipe(BaseModel):
    """What ``manipipe perception-train RECIPE`` trains, on what, how long."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["segmentation", "endpoints", "rope"] = Field(
        description="segmentation: the cable-mask U-Net; endpoints: the end-point detector U-Net; rope: both heads "
        "in one RopeNet (one pass for both, the shipped network).")
    dataset: str = Field(description="The dataset folder (relative to the current directory).")
    input_size: tuple[int, int] = Field(default=(320, 200), description="The network's input (W, H) in pixels.")
    crop_size: tuple[int, int] | None = Field(
        default=None, description="Train on random (W, H) crops of the fitted image (the network is fully "
        "convolutional: it still runs on the whole input_size image); None: the whole image.")
    widths: list[int] = Field(default=[16, 32, 64, 96], min_length=2, max_length=6)
    steps: int = Field(default=3000, ge=1, le=1_000_000)
    batch_size: int = Field(default=8, ge=1, le=512)
    learning_rate: float = Field(default=1e-3, gt=0.0, le=1.0)
    weight_decay: float = Field(default=1e-4, ge=0.0, le=1.0)
    seed: int = Field(default=0, ge=0)
    held_out_every: int = Field(default=10, ge=2, description="Every n-th frame is held out of training.")
    checkpoint_every: int = Field(default=100, ge=1)
    log_every: int = Field(default=20, ge=1)
    threads: int = Field(default=0, ge=0, le=256, description="torch threads (0: torch's default).")
    sigma_cells: float = Field(default=1.5, gt=0.0, le=10.0, description="End-point heatmap Gaussian (cells).")
    threshold: float = Field(default=0.3, gt=0.0, lt=1.0, description="End-point score threshold when scoring.")
    endpoint_weight: float = Field(default=1.0, gt=0.0, le=100.0,
                                   description="rope: the end-point loss's weight beside the mask loss.")
    fit: Literal["sampled", "area"] = Field(
        default="sampled", description="How a frame is fitted to the network's input (in training and when the "
        "weights run): sampled: a bilinear sample at each input pixel (what OpenCV's warpAffine does, whatever its "
        "interpolation flag: a 960x600 frame at a third is point-sampled, aliased); area: the frame averaged over "
        "each input pixel's footprint first (a box filter as wide as the scale), anti-aliased.")
    mask_labels: Literal["binary", "area"] = Field(
        default="binary", description="The mask head's target at the input's scale: binary: 1 wherever the "
        "sample touches a cable; area: the fraction of each input pixel the cables cover (soft targets for the "
        "BCE + Dice loss), so the logits mapped back to the frame and cut at one half can trace a cable's edge "
        "within the input pixel (at a third of 960x600, a perfect binary label mapped back scores IoU ~0.92, a "
        "perfect coverage ~0.98: `benchmarks/dlo_perception.py`'s resolution ceiling).")
    ends: Literal["rope", "every_cable"] = Field(
        default="rope", description="The end points the detector is taught: the manipulated rope's two, or every "
        "cable's (the rope's and the other cables'; needs a dataset of version 2, whose labels have them; "
        "`ariadne` then walks between them and picks the rope).")
    init: str | None = Field(
        default=None, description="A weights file to start from (relative to the current directory, like "
        "dataset; 'shipped': the package's rope network): a second schedule or a fine-tune of a trained network of "
        "the same kind, widths and input_size (its optimizer starts afresh); None: random initial weights.")
    augment: Augment = Field(default_factory=Augment)

    @field_validator("init")
    @classmethod
    def _init_is_weights(cls, init: str | None, info: ValidationInfo) -> str | None:
        base = (info.context or {}).get("base") if isinstance(info.context, dict) else None
        if init is not None and init != "shipped" and base is not None:  # from a file for a run; in code: train()
            problem = weights_file_problem(Path(base) / Path(init).expanduser(), str(info.data.get("kind", "rope")))
            if problem is not None:
                raise ValueError(f"{init}: {problem}")
        return init

    @model_validator(mode="after")
    def _sizes(self) -> TrainingRecipe:
        if self.kind == "rope" and len(self.widths) < 3:
            raise ValueError("a rope network needs at least 3 widths (its end-point head works at stride 4)")
        multiple = 2 ** (len(self.widths) - (0 if self.kind == "rope" else 1))
        for name in ("input_size", "crop_size"):
            size = getattr(self, name)
            if size is None:
                continue
            width, height = size
            if width % multiple or height % multiple or width < multiple or height < multiple:
                raise ValueError(f"{name} {width}x{height} must be multiples of {multiple} (2 ** (len(widths) - 1), "
                                 "2 ** len(widths) for a rope network)")
        if self.crop_size is not None and (self.crop_size[0] > self.input_size[0]
                                           or self.crop_size[1] > self.input_size[1]):
            raise ValueError(f"crop_size {self.crop_size} must fit inside input_size {self.input_size}")
        return self


@dataclass(frozen=True)
class Sample:
    """One augmented training image at the network's input size and its labels."""

    rgb: NDArray[np.uint8]
    cables: NDArray[np.bool_]
    """The cable mask at the input's scale (``mask_labels: area``: where the coverage is at least one half)."""
    endpoints: NDArray[np.float64]
    cover: NDArray[np.float32] | None = None
    """The mask head's target: the cable coverage per input pixel (``mask_labels: area``); None: ``cables``."""


def fit_matrix(frame_size: tuple[int, int], input_size: tuple[int, int], *, zoom: float, flip_u: bool,
            flip_v: bool) -> NDArray[np.float64]:
    """The 2x3 map (pixel-centre coordinates) from the frame to the input: fit, zoom about the centre, flip."""
    (fw, fh), (iw, ih) = frame_size, input_size
    scale = min(iw / fw, ih / fh) * zoom
    sx, sy = (-scale if flip_u else scale), (-scale if flip_v else scale)
    return np.array([[sx, 0.0, iw / 2 - sx * fw / 2], [0.0, sy, ih / 2 - sy * fh / 2]])


def fit_image(image: NDArray[Any], matrix: NDArray[np.float64], size: tuple[int, int], fit: str, *,
              border: int = cv2.BORDER_REFLECT) -> NDArray[Any]:
    """``image`` through the 2x3 ``matrix`` (pixel-centre coordinates) onto a ``size`` (W, H) grid.

    ``fit``: ``sampled``, a bilinear sample at each output pixel; ``area``, the image first box-filtered
    over the output pixel's footprint (the integer nearest the inverse scale, when above 1), so each
    output pixel is about the average of the frame pixels it covers.
    """
    source = image
    if fit == "area":
        side = round(1.0 / math.sqrt(abs(float(np.linalg.det(matrix[:, :2])))))
        if side > 1:
            source = cv2.blur(image, (side, side), borderType=cv2.BORDER_REFLECT)
    return np.asarray(cv2.warpAffine(source, opencv_matrix(matrix), size, flags=cv2.INTER_LINEAR, borderMode=border))


def warp_points(matrix: NDArray[np.float64], points: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(n, 2)`` pixel points mapped by the 2x3 ``matrix``."""
    return np.asarray(points @ matrix[:, :2].T + matrix[:, 2], dtype=np.float64)


def opencv_matrix(matrix: NDArray[np.float64]) -> NDArray[np.float64]:
    """The same map in OpenCV's pixel-index coordinates (a pixel's centre at its index, not index + 0.5)."""
    shift = matrix[:, :2] @ np.array([0.5, 0.5]) + matrix[:, 2] - 0.5
    return np.column_stack([matrix[:, :2], shift])


def background_bank(augment: Augment, input_size: tuple[int, int], seed: int) -> list[NDArray[np.uint8]]:
    """``augment.backgrounds`` photograph-like backgrounds (``photo_texture``) at least ``input_size`` large.

    Drawn from their own streams (``[seed, 2, k]``), so a resumed training pastes on the same ones.
    """
    from manipipe.core.scenes.appearance import photo_texture

    if augment.background <= 0:
        return []
    side = max(input_size)
    return [photo_texture(side, np.random.default_rng([seed, 2, k])) for k in range(augment.backgrounds)]


def paste_on_background(rgb: NDArray[np.uint8], cables: NDArray[np.bool_], background: NDArray[np.uint8],
              rng: np.random.Generator) -> NDArray[np.uint8]:
    """``rgb``'s cables (their mask grown by a pixel, for the anti-aliased edge) on a flipped crop of ``background``."""
    height, width = rgb.shape[:2]
    top = int(rng.integers(0, background.shape[0] - height + 1))
    left = int(rng.integers(0, background.shape[1] - width + 1))
    window = background[top:top + height, left:left + width]
    window = window[::-1 if rng.random() < 0.5 else 1, ::-1 if rng.random() < 0.5 else 1]
    keep = cv2.dilate(cables.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    return np.where(keep[..., None], rgb, window).astype(np.uint8)


def prepare(frame: Frame, input_size: tuple[int, int], augment: Augment | None,
            rng: np.random.Generator | None, crop: tuple[int, int] | None = None,
            backgrounds: Sequence[NDArray[np.uint8]] = (), *, ends: str = "rope", fit: str = "sampled",
            mask_labels: str = "binary") -> Sample:
    """``frame`` at the network's input size; augmented (geometry, colour, sensor) when ``augment`` and ``rng``.

    With ``crop`` (and ``rng``), a random ``(W, H)`` window of the fitted image instead of all of it. With
    ``backgrounds`` (:func:`background_bank`), ``augment.background`` of the frames have their cables pasted
    on one of them before the colour and sensor effects. ``ends``: ``rope`` labels the rope's two end
    points, ``every_cable`` also the other cables' (the frame must have them).
    """
    height, width = frame.rgb.shape[:2]
    if augment is None or rng is None:
        matrix = fit_matrix((width, height), input_size, zoom=1.0, flip_u=False, flip_v=False)
    else:
        matrix = fit_matrix((width, height), input_size, zoom=float(rng.uniform(*augment.scale)),
                            flip_u=augment.flip and bool(rng.random() < 0.5),
                            flip_v=augment.flip and bool(rng.random() < 0.5))
    if crop is not None and rng is not None:
        matrix = matrix.copy()
        matrix[:, 2] -= (float(rng.integers(0, input_size[0] - crop[0] + 1)),
                         float(rng.integers(0, input_size[1] - crop[1] + 1)))
        input_size = crop
    rgb = np.asarray(fit_image(frame.rgb, matrix, input_size, fit), dtype=np.uint8)
    cover = None
    if mask_labels == "area":
        cover = np.clip(fit_image(frame.cables.astype(np.float32), matrix, input_size, "area"), 0.0, 1.0)
        cables = cover >= 0.5
    else:
        cables = fit_image(frame.cables.astype(np.uint8), matrix, input_size, "sampled") > 0
    points = frame.endpoints
    if ends == "every_cable" and frame.other_ends is not None and len(frame.other_ends):
        points = np.vstack([frame.endpoints, frame.other_ends])
    endpoints = warp_points(matrix, points)
    if augment is not None and rng is not None:
        if backgrounds and rng.random() < augment.background:
            touched = cables if cover is None else cover > 0
            rgb = paste_on_background(rgb, touched, backgrounds[int(rng.integers(len(backgrounds)))], rng)
        rgb = _colour(rgb, augment, rng)
    return Sample(rgb=np.asarray(rgb, dtype=np.uint8), cables=np.asarray(cables), endpoints=endpoints,
                  cover=None if cover is None else np.asarray(cover, dtype=np.float32))


def _colour(rgb: NDArray[np.uint8], augment: Augment, rng: np.random.Generator) -> NDArray[np.uint8]:
    image = rgb
    if augment.hue_deg > 0:
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV).astype(np.float64)
        hsv[..., 0] = (hsv[..., 0] + rng.uniform(-augment.hue_deg, augment.hue_deg) / 2.0) % 180.0
        image = np.asarray(cv2.cvtColor(hsv.astype(np.uint8), cv2.COLOR_HSV2RGB), dtype=np.uint8)
    gain = 1.0 + rng.uniform(-augment.colour, augment.colour, size=3)
    offset = rng.uniform(-augment.colour, augment.colour, size=3) * 64.0
    out = np.asarray(image, dtype=np.float64) * gain + offset
    return camera_effects(out, rng, blur=augment.blur, noise=(augment.noise, augment.noise), jpeg=0.5,
                          quality=augment.jpeg)


def camera_effects(image: NDArray[np.floating] | NDArray[np.uint8], rng: np.random.Generator, *, blur: float,
                   noise: tuple[float, float], jpeg: float, quality: tuple[int, int]) -> NDArray[np.uint8]:
    """A camera's degradations: blur, noise, JPEG; shared by the data generator and training.

    A Gaussian blur with probability ``blur`` (sigma 0.5-1.5 px), Gaussian noise whose std is drawn
    from ``noise`` (8-bit levels), JPEG compression with probability ``jpeg`` at a quality drawn from
    ``quality``.
    """
    out = np.asarray(image, dtype=np.float64)
    if rng.random() < blur:
        out = np.asarray(cv2.GaussianBlur(out, (0, 0), float(rng.uniform(0.5, 1.5))), dtype=np.float64)
    std = noise[0] if noise[0] == noise[1] else float(rng.uniform(*noise))
    if std > 0:
        out = out + rng.normal(0.0, std, size=out.shape)
    degraded = np.clip(out, 0, 255).astype(np.uint8)
    if rng.random() < jpeg:
        level = int(rng.integers(quality[0], quality[1] + 1))
        ok, encoded = cv2.imencode(".jpg", degraded, [cv2.IMWRITE_JPEG_QUALITY, level])
        if ok:
            degraded = np.asarray(cv2.imdecode(encoded, cv2.IMREAD_UNCHANGED), dtype=np.uint8)
    return degraded


def _tensor(images: list[NDArray[np.uint8]]) -> torch.Tensor:
    return torch.from_numpy(np.stack(images)).permute(0, 3, 1, 2).float() / 255.0


def _loss(network: RopeNetwork, samples: list[Sample], recipe: TrainingRecipe) -> torch.Tensor:
    """The mask loss (BCE + Dice) and/or the end-point loss, summed, of whichever heads ``network`` has."""
    outputs = heads(network, _tensor([s.rgb for s in samples]))
    total = torch.zeros(())
    if "segmentation" in outputs:
        output = outputs["segmentation"]
        target = torch.from_numpy(np.stack([s.cables if s.cover is None else s.cover
                                            for s in samples])[:, None].astype(np.float32))
        bce = torch.nn.functional.binary_cross_entropy_with_logits(output, target)
        p = torch.sigmoid(output)
        dice = 1.0 - (2.0 * (p * target).sum() + 1.0) / (p.sum() + target.sum() + 1.0)
        total = total + bce + dice
    if "endpoints" in outputs:
        output = outputs["endpoints"]
        cells = (int(output.shape[-2]), int(output.shape[-1]))
        heat, offset, where = endpoint_targets([s.endpoints for s in samples], cells=cells,
                                               stride=endpoint_stride(network), sigma=recipe.sigma_cells)
        weight = recipe.endpoint_weight if "segmentation" in outputs else 1.0
        total = total + weight * endpoint_loss(output, heat, offset, where)
    return total


def _progress(total: int, initial: int, description: str) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=description, unit="step", file=sys.stderr, dynamic_ncols=True,
                mininterval=0.5)


def train(recipe: TrainingRecipe, *, base: Path, out: Path, resume: bool = False, progress: bool = True,
          stop_after: int | None = None) -> dict[str, Any]:
    """Run ``recipe`` (its dataset relative to ``base``, the current directory for the command) into ``out``.

    Returns the summary.

    Args:
        recipe: what to train.
        base: the folder the recipe's relative dataset path starts from.
        out: the run folder (checkpoints, weights, metrics, summary).
        resume: continue from ``out``'s checkpoint (refused when it was written by another recipe).
        progress: show a progress bar.
        stop_after: stop (checkpointed) after this many steps in total, as a killed run would; None: run on.

    Raises:
        InputError: an unreadable dataset or checkpoint, or a checkpoint of another recipe.
    """
    dataset = DloDataset(base / recipe.dataset)
    if recipe.ends == "every_cable" and dataset.info.get("version", 1) < 2:
        raise InputError(f"{dataset.directory}: ends: every_cable needs the other cables' end points, which this "
                         "version-1 dataset lacks; label them with `manipipe perception-data SPEC --out "
                         f"{dataset.directory}` (no frame is rendered again)")
    held = [i for i in range(len(dataset)) if i % recipe.held_out_every == recipe.held_out_every - 1]
    training = [i for i in range(len(dataset)) if i not in set(held)] or list(range(len(dataset)))
    if recipe.threads:
        torch.set_num_threads(recipe.threads)
    torch.manual_seed(recipe.seed)
    network = build_network(recipe.kind, recipe.widths)
    start = initial_weights(recipe, base) if recipe.init is not None else None
    if start is not None:
        network.load_state_dict(start.network.state_dict())
    optimizer = torch.optim.AdamW(network.parameters(), lr=recipe.learning_rate, weight_decay=recipe.weight_decay)
    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda s: 0.5 * (1.0 + math.cos(math.pi * min(s, recipe.steps) / recipe.steps)))
    rng = np.random.default_rng(recipe.seed)
    backgrounds = background_bank(recipe.augment, recipe.crop_size or recipe.input_size, recipe.seed)
    step, log = 0, []
    checkpoint = out / CHECKPOINT
    recipe_json = recipe.model_dump(mode="json")
    if resume and checkpoint.is_file():
        state = read_checkpoint(checkpoint)
        if _as_recipe(state.get("recipe")) != recipe_json:
            raise InputError(f"{checkpoint}: written by another recipe; resume with the same recipe or a new --out")
        network.load_state_dict(state["network"])
        optimizer.load_state_dict(state["optimizer"])
        schedule.load_state_dict(state["schedule"])
        rng.bit_generator.state = from_safe(state["rng"])
        step, log = int(state["step"]), list(from_safe(state["log"]))
    out.mkdir(parents=True, exist_ok=True)
    bar = _progress(recipe.steps, step, f"train {recipe.kind}") if progress else None
    network.train()
    end = recipe.steps if stop_after is None else min(recipe.steps, stop_after)
    saved = step if resume and step else 0  # the step of this run's checkpoint there (0: none yet)
    try:
        while step < end:
            picks = rng.choice(training, size=recipe.batch_size, replace=len(training) < recipe.batch_size)
            samples = [prepare(dataset[int(i)], recipe.input_size, recipe.augment, rng, recipe.crop_size, backgrounds,
                               ends=recipe.ends, fit=recipe.fit, mask_labels=recipe.mask_labels)
                       for i in picks]
            loss = _loss(network, samples, recipe)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()  # type: ignore[no-untyped-call]
            optimizer.step()
            schedule.step()
            step += 1
            if step % recipe.log_every == 0 or step == recipe.steps:
                log.append({"step": step, "loss": round(float(loss.detach()), 6)})
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{float(loss.detach()):.4f}")
            if step % recipe.checkpoint_every == 0 or step == end:
                write_checkpoint(checkpoint, {"recipe": recipe_json, "network": network.state_dict(),
                                              "optimizer": optimizer.state_dict(), "schedule": schedule.state_dict(),
                                              "rng": to_safe(rng.bit_generator.state), "step": step,
                                              "log": to_safe(log)})
                saved = step
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        raise TrainingInterrupted(saved) from None
    if bar is not None:
        bar.close()
    summary: dict[str, Any] = {"kind": recipe.kind, "steps": step, "finished": step >= recipe.steps,
                               "frames": len(dataset), "training_frames": len(training), "held_out_frames": len(held),
                               "losses": log[-1:] if log else []}
    (out / "metrics.jsonl").write_text("".join(json.dumps(row) + "\n" for row in log))
    if step >= recipe.steps:
        network.eval()
        summary["held_out"] = score(network, recipe, [dataset[i] for i in held])
        save_weights(out / "weights.ckpt", network, kind=recipe.kind, input_size=recipe.input_size,
                     recipe=recipe_json, training={"steps": step, "final_loss": log[-1]["loss"] if log else None,
                                                   "held_out": summary["held_out"],
                                                   **({"init": {"path": recipe.init, "training": start.training}}
                                                      if start is not None else {})})
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def initial_weights(recipe: TrainingRecipe, base: Path) -> LoadedWeights:
    """The weights ``recipe.init`` names (relative to ``base``), checked to fit the recipe's network.

    Raises:
        InputError: one line naming the file, when it is not such weights or they are of another kind,
            widths or input size.
    """
    assert recipe.init is not None
    from .inference import SHIPPED

    path = SHIPPED / "rope.ckpt" if recipe.init == "shipped" else base / Path(recipe.init).expanduser()
    try:
        start = load_weights(path, kind=None)
    except InputError as error:
        raise InputError(f"init: {error}") from None
    theirs = {"kind": start.kind, "widths": list(start.network.widths), "input_size": tuple(start.input_size)}
    ours = {"kind": recipe.kind, "widths": list(recipe.widths), "input_size": tuple(recipe.input_size)}
    for field, value in theirs.items():
        if value != ours[field]:
            raise InputError(f"init: {path}: weights of {field} {value}, the recipe trains {field} {ours[field]}; "
                             f"start from weights of the recipe's {field} or set init: null")
    return start


def _as_recipe(stored: Any) -> Any:
    """A checkpoint's recipe read with today's fields (one added since takes its default); as stored if unreadable."""
    try:
        return TrainingRecipe.model_validate(stored).model_dump(mode="json")
    except ValueError:
        return stored


@torch.no_grad()
def score(network: RopeNetwork, recipe: TrainingRecipe, frames: list[Frame]) -> dict[str, float]:
    """Held-out scores: mean mask IoU (a segmentation head) and/or mean end-point error in frame pixels (endpoints)."""
    if not frames:
        return {}
    ious: list[float] = []
    errors: list[float] = []
    for frame in frames:
        sample = prepare(frame, recipe.input_size, None, None, ends=recipe.ends, fit=recipe.fit,
                         mask_labels=recipe.mask_labels)
        outputs = heads(network, _tensor([sample.rgb]))
        if "segmentation" in outputs:
            predicted = outputs["segmentation"][0, 0].numpy() > 0.0
            union = np.logical_or(predicted, sample.cables).sum()
            ious.append(float(np.logical_and(predicted, sample.cables).sum() / union) if union else 1.0)
        if "endpoints" in outputs:
            height, width = frame.rgb.shape[:2]
            to_frame = min(recipe.input_size[0] / width, recipe.input_size[1] / height)
            peaks = decode_peaks(outputs["endpoints"][0], stride=endpoint_stride(network), threshold=recipe.threshold,
                                 top_k=len(sample.endpoints) + 2, min_distance_px=2.0)
            for point in sample.endpoints:
                distances = [math.hypot(u - point[0], v - point[1]) for u, v, _ in peaks]
                errors.append((min(distances) if distances else float(max(recipe.input_size))) / to_frame)
    result: dict[str, float] = {}
    for key, values in (("mask_iou", ious), ("endpoint_error_px", errors)):
        if values:
            result[key] = round(float(np.mean(values)), 4)
            result[f"{key}_median"] = round(float(np.median(values)), 4)
    return result
