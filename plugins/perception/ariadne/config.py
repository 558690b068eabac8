"""Parameters of the ``ariadne`` perception plugin (pydantic only: no scikit-image or OpenCV import)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from manipipe.core.config import ComponentConfig
from manipipe.plugins.perception.learned.config import DloEndpointsConfig, DloSegmentationConfig
from manipipe.plugins.perception.threshold.config import ThresholdConfig

__all__ = ["AriadneConfig"]


def _all_components() -> ThresholdConfig:
    # every cable-like component: the walk, not the mask, isolates the rope between its end points
    return ThresholdConfig(keep="all")


class AriadneConfig(ComponentConfig):
    """How :class:`~manipipe.plugins.perception.ariadne.perception.AriadnePerception` finds the rope.

    The mask restricts where superpixels lie (Ariadne+ style); without one (``mask: none``) the whole
    image is over-segmented, as in the original Ariadne. The end points seed the walk.
    """

    mask: Literal["threshold", "learned", "ground_truth", "none"] = Field(
        default="threshold",
        description="threshold: superpixels only inside the `threshold` perception's mask (params under "
        "`threshold`); learned: inside the `dlo_segmentation` network's cable mask (params under `segmentation`; "
        "every piece kept); ground_truth: inside the simulator's mask of every cable (the rope and the others: "
        "a perfect semantic mask, privileged, for ablations); none: SLIC over the whole image (the original "
        "Ariadne).",
    )
    segmentation: DloSegmentationConfig = Field(
        default_factory=lambda: DloSegmentationConfig(keep="all"),
        description="The `dlo_segmentation` params for mask: learned.",
    )
    threshold: ThresholdConfig = Field(
        default_factory=_all_components,
        description="The `threshold` perception's params for the mask (and the skeleton's end points); it keeps "
        "every component by default, the walk picks the rope among them.",
    )
    endpoints: Literal["detector", "mask_skeleton", "ground_truth", "ground_truth_every_cable"] = Field(
        default="mask_skeleton",
        description="detector: the `dlo_endpoints` network's candidates (params under `detector`), paired by "
        "walks, one pair chosen (`choose`); mask_skeleton: the ends of the mask's longest skeleton trail (needs a "
        "mask); ground_truth: the simulator's rope end vertices projected (privileged, for ablations); "
        "ground_truth_every_cable: those and every other cable's end points (the observation's ground truth "
        "`extras['other_cable_ends_px']`, as the benchmark gives them), paired and chosen as the detector's are: "
        "how well the walk and `choose` tell the rope from other cables.",
    )
    detector: DloEndpointsConfig = Field(default_factory=DloEndpointsConfig,
                                         description="The `dlo_endpoints` params for endpoints: detector.")
    candidates: int = Field(
        default=10, ge=2, le=32,
        description="endpoints: detector: the strongest this many end-point candidates are paired by walks "
        "(a greedy walk from each to the first other one it reaches: one cable per pair), then each pair walked; "
        "the detector keeps at least this many (its `top_k` is raised to it).")
    choose: Literal["longest", "likeliest", "matching", "length"] = Field(
        default="longest",
        description="Of the cables walked between detected end points, the rope is the longest (other cables in "
        "view are shorter: the detector finds every cable's ends) or the likeliest walk (mean log-likelihood per "
        "step; for a detector of the rope's own ends); matching: every pair of the strongest `candidates` (at most "
        "12) is walked, the ends are matched one cable per pair (as many pairs as close, then the largest summed "
        "likelihood) and the rope is the longest matched cable (more often right among other cables, several "
        "times slower); length: the walk whose length is nearest the rope's known length (`rope_length_m` or "
        "`rope_length_px`: a longer cable, or a walk that turned onto another cable at a crossing, is as wrong as "
        "a shorter one).")
    rope_length_m: float = Field(
        default=0.0, ge=0.0, le=100.0,
        description="choose: length: the rope's length in metres, measured in the image through the observation's "
        "camera on the work plane (pixels per metre at the image centre); 0: not given.")
    rope_length_px: float = Field(
        default=0.0, ge=0.0, le=1e6,
        description="choose: length: the rope's length in image pixels (a fixed camera, or images without a "
        "calibrated camera); 0: not given.")
    feedback: Literal["grasps", "none"] = Field(
        default="grasps",
        description="grasps: within an episode, learn from the robot's own grasps which cable is the rope "
        "(interactive perception; other cables never move): the rope lies where the last grasp that held let go, "
        "so a walk through a pixel where the gripper then closed and caught nothing is not the rope, the walk "
        "through that release point is, and one through no void grasp beats one through an older void grasp. "
        "The closed walks are ranked by this before `choose`; forgotten at every scene reset. none: every image "
        "on its own.",
    )
    widen: Literal["none", "all_pairs"] = Field(
        default="none",
        description="feedback: grasps, when the grasps say the best walk is not the rope (it runs through a pixel "
        "where the gripper since caught nothing, or a grasp that held let go where no walk runs): all_pairs: walk "
        "every other pair of the strongest `candidates` too (as choose: matching does, but only then) and choose "
        "again among every closed walk; none: choose among the paired walks only.",
    )
    motion: Literal["none", "difference"] = Field(
        default="none",
        description="difference: within an episode, also rank the closed walks (after feedback's grasps, before "
        "`choose`) by how much of them lies where the image changed since the last grasp that held: nothing else "
        "on the table moves, so what changed is where that grasp moved the rope. none: no image is remembered.",
    )
    motion_threshold: float = Field(
        default=30.0, gt=0.0, le=255.0,
        description="motion: difference: a pixel changed when a colour channel of the image's area-averaged copy "
        "(at most `motion_width_px` wide) moved by more than this (0-255).",
    )
    motion_width_px: int = Field(
        default=320, ge=32, le=4096,
        description="motion: difference: the width of the copy the images are compared on (and remembered at).",
    )
    feedback_radius_px: float = Field(
        default=12.0, gt=0.0, le=200.0,
        description="feedback: grasps: a walk passes through a grasp or release pixel when its curve comes this "
        "close (image pixels).",
    )
    superpixels: Literal["auto", "mask_slic", "slic"] = Field(
        default="auto",
        description="slic: scikit-image SLIC (masked by the mask if any); mask_slic: SLIC's k-means on the mask's "
        "pixels only (cost proportional to the mask's area); auto: mask_slic with a mask, slic without.",
    )
    working_width_px: float = Field(
        default=4.0, ge=0.0, le=100.0,
        description="The walk runs on a copy of the image scaled so the rope is about this many pixels wide (by "
        "the integer fraction nearest to it, never enlarged); the path and the mask are mapped back to the image "
        "(the mask clipped to the input mask's "
        "edges). 0: at the image's own size.",
    )
    superpixel_px: float = Field(
        default=0.0, ge=0.0, le=200.0,
        description="Superpixel side in pixels; 0: 1.5 x the rope's width measured on the mask (16 px without a mask).",
    )
    compactness: float = Field(default=10.0, gt=0.0, le=1000.0, description="SLIC's colour/space trade-off.")
    sigma: float = Field(default=1.0, ge=0.0, le=10.0, description="SLIC's Gaussian pre-smoothing (slic only).")
    iterations: int = Field(default=5, ge=1, le=50, description="k-means rounds of mask_slic.")
    walks: int = Field(
        default=8, ge=1, le=256,
        description="Walks tried, half from each end point: the first of each end greedy, the rest sampled.",
    )
    greedy_agreement: float = Field(
        default=0.8, gt=0.0, le=1.01,
        description="The sampled walks are skipped when both greedy walks (one from each end) close and share at "
        "least this fraction of their superpixels (intersection over union): the path is settled. 1.01: always "
        "sample.",
    )
    color_sigma: float = Field(
        default=12.0, gt=0.0, le=200.0,
        description="CIELAB distance scale of the visual likelihood (to the mean colour walked so far).",
    )
    bands: int = Field(
        default=1, ge=1, le=8,
        description="Colours a rope may show in turn (a banded rope): the visual likelihood is to the nearest "
        "colour walked so far, and a new colour costs new_band_likelihood while fewer than this were seen. "
        "1: one colour (Ariadne's).",
    )
    new_band_likelihood: float = Field(
        default=0.2, gt=0.0, le=1.0, description="bands > 1: the visual likelihood of a colour not walked yet.")
    kappa: float = Field(
        default=1.0, ge=0.0, le=100.0,
        description="von Mises concentration of the turn likelihood exp(kappa (cos(turn) - 1)): at 1 a 90 deg turn "
        "keeps 0.37 of a straight step's likelihood (at 4, 0.018: every turn over 75 deg fell below "
        "min_likelihood, so a kinked rope was not walked).",
    )
    max_turn_deg: float = Field(default=90.0, gt=0.0, le=180.0, description="Largest turn between two steps.")
    gap_px: float = Field(
        default=-1.0, ge=-1.0, le=500.0,
        description="Superpixels whose centroids lie within this many pixels are also candidates (to cross a gap "
        "where something hides the rope); -1: three superpixel sides; 0: touching superpixels only.",
    )
    end_radius_px: float = Field(
        default=0.0, ge=0.0, le=500.0,
        description="A walk is closed on reaching a superpixel within this distance of the other end point "
        "(never less than the superpixel side).",
    )
    max_nodes: int = Field(default=500, ge=2, le=100000, description="A walk longer than this is abandoned.")
    min_likelihood: float = Field(
        default=0.05, ge=0.0, lt=1.0,
        description="A candidate below this likelihood is never taken; a walk with none is abandoned.",
    )
    smoothing_px: float = Field(
        default=1.0, ge=0.0, le=50.0,
        description="RMS distance the B-spline may keep from the walk's centroids (0: through them).",
    )
    n_keypoints: int = Field(default=64, ge=2, le=1000, description="Key points of the path, uniform in arc length.")

    @model_validator(mode="after")
    def _consistent(self) -> AriadneConfig:
        if self.choose == "length" and (self.rope_length_m > 0) == (self.rope_length_px > 0):
            raise ValueError("choose: length needs the rope's length: rope_length_m (metres, through the camera) or "
                             "rope_length_px (image pixels), one of them")
        if self.choose == "matching" and self.candidates > 12:
            raise ValueError(f"choose: matching walks every pair of at most 12 candidates, got candidates: "
                             f"{self.candidates}")
        if self.endpoints == "mask_skeleton" and self.mask in ("none", "ground_truth"):
            raise ValueError(f"endpoints: mask_skeleton needs a rope mask (mask: threshold or learned; not "
                             f"{self.mask}), or use endpoints: detector or ground_truth")
        if self.superpixels == "mask_slic" and self.mask == "none":
            raise ValueError("superpixels: mask_slic needs a mask (mask: threshold or learned); use slic or auto")
        return self
