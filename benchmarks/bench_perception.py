"""Rope perception per 960x600 frame of the hard appearance, on one core (issue 15's time goals).

Group ``dlo_perception``: ``perceive`` of each rope perception on the same MuJoCo renders of the
``hard`` look (any rope and table colours, other cables crossing the rope, moved lights; drawn as
``manipipe perception-data examples/perception/data.yaml`` draws its frames, sensor effects included),
torch and OpenCV held to one thread:

* ``threshold``: Otsu and the skeleton (the baseline that must fall on this look);
* ``ariadne_given_mask``: the Ariadne walk alone, given the simulator's mask of every cable and the
  rope's true end points (goal: <= 25 ms);
* ``dlo_segmentation``: the learned cable mask and its skeleton path;
* ``ariadne_learned``: the whole learned stack, the walk on the learned mask between the detected
  end points (goal: <= 60 ms).

Each row's ``info`` has the mean mask IoU and path error (px) over the renders, so a speed-up that
loses the rope shows. Accuracy over many held-out frames is ``benchmarks/dlo_perception.py``'s.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np

from benchmarks.common import Benchmark, Prepared
from benchmarks.dlo_perception import COMPONENTS, ROOT, observation, scores

PACKAGES = ("mujoco", "torch", "opencv-python-headless", "scikit-image")
"""Distributions whose versions the runner records for this module."""

FRAMES = 4
"""Renders the components are timed on, in turn (each call perceives one)."""

ROWS = ("threshold", "ariadne_given_mask", "dlo_segmentation", "ariadne_learned")
GOALS_MS = {"ariadne_given_mask": 25.0, "ariadne_learned": 60.0}


@lru_cache(maxsize=1)
def hard_frames() -> tuple[Any, ...]:
    """``FRAMES`` labelled MuJoCo renders of the hard look at 960x600 (the data spec's draws, seed 5)."""
    from manipipe.core.spec import load_model_file
    from manipipe.plugins.tasks.rope_reshape.perception_data import PerceptionDataSpec, render_frame
    from manipipe.registry import get_registry

    spec = load_model_file(ROOT / "examples" / "perception" / "data.yaml", PerceptionDataSpec,
                           overrides=["seed=5", "simulators=[mujoco]", "randomise.appearances=[hard]"])
    simulator = get_registry().build("simulator", "mujoco", {})
    try:
        return tuple(render_frame(spec, index, {"mujoco": simulator}) for index in range(FRAMES))
    finally:
        simulator.close()


def _setup(row: str) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        import cv2
        import torch

        from manipipe.registry import get_registry

        cv2.setNumThreads(1)
        torch.set_num_threads(1)
        plugin, params = COMPONENTS[row]
        component = get_registry().build("perception", plugin, params)
        seen = [observation(frame) for frame in hard_frames()]
        percept_rng = np.random.default_rng(int(rng.integers(1 << 30)))
        found = [scores(component.perceive(obs, rng=percept_rng), frame)
                 for obs, frame in zip(seen, hard_frames(), strict=True)]
        hits = [s for s in found if s["found"]]
        info: dict[str, Any] = {
            "frames": len(found), "found": len(hits),
            "mean_iou": round(float(np.mean([s["iou"] for s in found])), 4),
            "mean_path_error_px": round(float(np.mean([s["path_error_px"] for s in hits])), 3) if hits else None,
        }
        if row in GOALS_MS:
            info["goal_ms"] = GOALS_MS[row]
        cycle = itertools.cycle(seen)
        return Prepared(func=lambda: component.perceive(next(cycle), rng=percept_rng), info=info)

    return setup


BENCHMARKS = [
    Benchmark(name=f"perceive_hard_{row}", group="dlo_perception", setup=_setup(row),
              params={"width": 960, "height": 600, "appearance": "hard", "engine": "mujoco", "frames": FRAMES,
                      "plugin": COMPONENTS[row][0], "config": COMPONENTS[row][1]},
              description=f"{COMPONENTS[row][0]}.perceive() on a 960x600 render of the hard look, one thread",
              throughput_items=1.0, throughput_unit="frames/s")
    for row in ROWS
]
