"""Parameters of the ``dqn`` grasp policy (pydantic only: no torch import here).

Defaults are the DLO paper's (Sec. V-E, V-F): five convolution layers with ReLU and batch
normalisation from the 10x16 state to a 10x16 Q-value map, Adam with a learning rate of 1e-4,
discount 0.5, batches of 132 from a rank-based prioritized replay, epsilon-greedy from 0.7
annealed to 0.1.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from manipipe.core.config import ComponentConfig
from manipipe.core.schedules import EpsilonSchedule

__all__ = ["DQNConfig"]


class DQNConfig(ComponentConfig):
    """Network, loss, target network, replay and exploration of the ``dqn`` policy."""

    encoding: Literal["one_hot", "raw"] = Field(
        default="one_hot",
        description="State input: one_hot = four channels (s == 0, 1, 2, 3); raw = one channel s / 3 (the paper's "
        "state matrix as it is).",
    )
    conv_layers: int = Field(default=5, ge=2, le=12, description="Convolution layers (the paper: five).")
    channels: int = Field(default=32, ge=1, le=512, description="Feature channels of the hidden convolutions.")
    kernel_size: int = Field(default=3, ge=1, le=9, description="Odd kernel size; 'same' padding keeps 10x16.")
    dilations: list[int] | None = Field(
        default=None,
        description="Dilation of each convolution (conv_layers entries; None: all 1, the paper's). Wider receptive "
        "fields without more weights, e.g. [1, 2, 4, 8, 1]: five 3x3 layers then see 31 cells instead of 11.")
    coord_channels: bool = Field(
        default=False, description="CoordConv (Liu et al. 2018): append each cell's row and column, scaled to [-1, 1], "
        "as two input channels, so the network can tell where on the grid a cell is.")
    input_features: list[str] = Field(
        default_factory=list,
        description="Feature planes of the state (State.features, named by the representation: grid_path gives "
        "release_drow, release_dcol, release_distance) appended as input channels. Empty: the paper's input, the "
        "grid alone.")
    feature_skip: float | None = Field(
        default=None,
        description="With input_features: a learned linear path from the feature planes straight to the Q-value "
        "map (a 1x1 convolution added to the network's output, each plane's weight starting at this value, in "
        "reward units per unit of the plane), so the network learns a correction to a prior such as grid_path's "
        "drag_gain instead of having to pass it through five layers. None: no such path (the paper's network).")
    avoid_repeats: bool = Field(
        default=False,
        description="Within an episode, when the state comes back unchanged (the grid identical), do not choose an "
        "action already tried in it: a grasp that left the grid as it was is not repeated (the greedy policy "
        "would repeat it forever, since the same state gives the same argmax). False: the paper's policy.")
    batch_norm: bool = Field(default=True, description="Spatial batch normalisation after each hidden convolution.")
    learning_rate: float = Field(default=1e-4, gt=0.0, le=1.0, description="Adam learning rate (the paper: 1e-4).")
    gamma: float = Field(default=0.5, ge=0.0, le=1.0, description="Discount of future rewards (the paper: 0.5).")
    batch_size: int = Field(default=132, ge=1, description="Replay batch size (the paper: 132).")
    buffer_size: int = Field(default=10_000, ge=1, description="Replay capacity, in transitions.")
    learn_starts: int = Field(default=32, ge=1, description="Transitions stored before the first gradient update.")
    loss: Literal["l2", "smooth_l1"] = Field(default="smooth_l1", description="TD loss of TorchRL's DQNLoss.")
    double_dqn: bool = Field(default=True, description="Double DQN: the online network picks the next action, "
                             "the target network values it.")
    target_update: Literal["soft", "hard"] = Field(
        default="soft", description="soft: Polyak averaging every update; hard: a copy every hard_update_every.")
    tau: float = Field(default=0.01, gt=0.0, le=1.0, description="soft: target <- (1 - tau) target + tau online.")
    hard_update_every: int = Field(default=100, ge=1, description="hard: gradient updates between copies.")
    grad_clip: float | None = Field(default=10.0, gt=0.0, description="Clip the gradient norm (None: no clipping).")
    replay: Literal["rank", "proportional", "uniform"] = Field(
        default="rank",
        description="Prioritized replay (Schaul et al. 2016): rank-based (power law, the paper's), proportional, "
        "or uniform.",
    )
    priority_alpha: float = Field(default=0.7, ge=0.0, description="Prioritization exponent alpha.")
    priority_beta: float = Field(default=0.5, ge=0.0, le=1.0, description="Importance-sampling exponent at step 0.")
    priority_beta_end: float = Field(default=1.0, ge=0.0, le=1.0, description="beta annealed linearly to this.")
    priority_beta_steps: int = Field(default=500, ge=1, description="Learn calls over which beta is annealed.")
    epsilon: EpsilonSchedule = Field(
        default=EpsilonSchedule(start=0.7, end=0.1, steps=500),
        description="epsilon-greedy exploration (the paper: 0.7 annealed to 0.1), advanced once per learn call "
        "(not for a demonstrator's planned alternatives, phase 'plan').",
    )
    demonstration_margin: float = Field(
        default=0.0, ge=0.0,
        description="DQfD's large-margin loss on demonstrated transitions (Hester et al. 2018): "
        "max_a [Q(s, a) + margin * (a != a_E)] - Q(s, a_E), pushing the demonstrator's action above the others by "
        "this margin (DQfD: 0.8). 0 turns it off (the paper's DQN learns from demonstrations by TD only).",
    )
    margin_weight: float = Field(default=1.0, ge=0.0, description="Weight lambda of the large-margin loss.")
    valid_actions_only: bool = Field(
        default=True,
        description="Act, explore and bootstrap (the max in the TD target) only over the state's valid_actions "
        "(cells showing the rope, s in {2, 3}), through TorchRL's action mask. False: all cells, as the paper, "
        "which learns that void grasps are worth 0.",
    )
    augment: Literal["none", "mirror"] = Field(
        default="none",
        description="mirror: also store every transition mirrored left-right, up-down and both (4x the replay per "
        "transition). Valid when the task is symmetric under mirroring the table about the camera's axis, as the "
        "rope task under its straight-down camera is (grid cells, grasp and release points and rope physics all "
        "mirror). none: the paper's replay.",
    )
    device: Literal["cpu", "cuda", "auto"] = Field(
        default="cpu", description="cpu; cuda (an error when no GPU is available); auto: cuda when available.")
    threads: int | None = Field(
        default=1, ge=1,
        description="torch CPU threads for the whole process (None: torch's default). One is the fastest for these "
        "small convolutions on a 2-core CPU and does not collapse when another process is busy (benchmarks/README.md).",
    )
    seed: int = Field(default=0, ge=0, description="Seed of the network initialisation and the replay sampler "
                      "(a pipeline reseeds it from its master seed).")

    @model_validator(mode="after")
    def _odd_kernel(self) -> DQNConfig:
        if self.kernel_size % 2 == 0:
            raise ValueError(f"kernel_size must be odd so that 'same' padding keeps the grid size, got "
                             f"{self.kernel_size}")
        return self

    @model_validator(mode="after")
    def _dilations_per_layer(self) -> DQNConfig:
        if self.dilations is not None:
            if len(self.dilations) != self.conv_layers:
                raise ValueError(f"dilations needs one entry per convolution ({self.conv_layers}), got "
                                 f"{len(self.dilations)}")
            if any(d < 1 or d > 16 for d in self.dilations):
                raise ValueError(f"dilations must be between 1 and 16, got {self.dilations}")
        return self

    @model_validator(mode="after")
    def _features_unique_and_not_mirrored(self) -> DQNConfig:
        if len(set(self.input_features)) != len(self.input_features):
            raise ValueError(f"input_features names a plane twice: {self.input_features}")
        if self.feature_skip is not None and not self.input_features:
            raise ValueError("feature_skip adds the input feature planes to the Q-values: name them in input_features")
        if self.input_features and self.augment == "mirror":
            raise ValueError("augment 'mirror' cannot be used with input_features (a feature plane's meaning under "
                             "a mirror is the representation's, e.g. an offset changes sign): use one of them")
        return self
