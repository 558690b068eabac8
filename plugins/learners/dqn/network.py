"""The DQN's network: a fully convolutional map from the state grid to one Q-value per cell (paper Fig. 6).

Input: a batch of state grids ``(B, rows, cols)`` with values 0..3 (s_t = 2 M_g_t + M_g*, Eq. 1),
encoded as four one-hot channels or as one channel s / 3, optionally followed by the state's feature
planes (``input_features``) and two coordinate channels (``coord_channels``, CoordConv). Then
``conv_layers - 1`` blocks of a 'same'-padded (optionally dilated) convolution, spatial batch
normalisation and ReLU, and a last convolution to one
channel: the Q-value map phi_Q(s_t) of the grid's size, flattened to ``rows * cols`` action values
in row-major order (action ``a = i * cols + j`` is cell ``(i, j)``). With ``feature_skip`` a 1x1
convolution of the feature planes alone is added to that map (a learned prior term).
"""

from __future__ import annotations

from typing import cast

import torch
from torch import nn

from .config import DQNConfig

__all__ = ["STATE_LEVELS", "GridQNetwork"]

STATE_LEVELS = 4
"""State cell values: 0 background, 1 target only, 2 current only, 3 overlap."""


class GridQNetwork(nn.Module):
    """Five (by default) convolutions with batch normalisation and ReLU; input and output the grid's size."""

    def __init__(self, config: DQNConfig, *, rows: int, cols: int) -> None:
        """Build the layers.

        Args:
            config: the policy's parameters (encoding, layers, channels, kernel size, batch norm).
            rows: grid rows (the paper: 10).
            cols: grid columns (the paper: 16).
        """
        super().__init__()
        self.rows, self.cols = rows, cols
        self.encoding = config.encoding
        self.features = len(config.input_features)
        self.coordinates = config.coord_channels
        in_channels = (STATE_LEVELS if config.encoding == "one_hot" else 1) + self.features + 2 * self.coordinates
        dilations = config.dilations or [1] * config.conv_layers
        layers: list[nn.Module] = []
        for layer, dilation in enumerate(dilations):
            padding = dilation * (config.kernel_size // 2)
            last = layer == len(dilations) - 1
            layers.append(nn.Conv2d(in_channels, 1 if last else config.channels, config.kernel_size, padding=padding,
                                    dilation=dilation, bias=last or not config.batch_norm))
            if last:
                break
            if config.batch_norm:
                layers.append(nn.BatchNorm2d(config.channels))
            layers.append(nn.ReLU())
            in_channels = config.channels
        self.body = nn.Sequential(*layers)
        self.skip: nn.Conv2d | None = None
        if config.feature_skip is not None:
            self.skip = nn.Conv2d(self.features, 1, 1, bias=False)
            nn.init.constant_(self.skip.weight, config.feature_skip)
        rows_axis = torch.linspace(-1.0, 1.0, rows).view(rows, 1).expand(rows, cols)
        cols_axis = torch.linspace(-1.0, 1.0, cols).view(1, cols).expand(rows, cols)
        self.register_buffer("coordinate_planes", torch.stack([rows_axis, cols_axis]), persistent=False)

    def encode(self, grid: torch.Tensor, features: torch.Tensor | None = None) -> torch.Tensor:
        """The network input ``(B, C, rows, cols)`` of state grids ``(B, rows, cols)`` and feature planes."""
        if self.encoding == "one_hot":
            levels = grid.long().clamp(0, STATE_LEVELS - 1)
            planes = nn.functional.one_hot(levels, STATE_LEVELS).permute(0, 3, 1, 2).float()
        else:
            planes = (grid.float() / float(STATE_LEVELS - 1)).unsqueeze(1)
        parts = [planes]
        if self.features:
            if features is None or features.shape[1] != self.features:
                raise ValueError(f"the network takes {self.features} feature planes, got "
                                 f"{None if features is None else features.shape[1]}")
            parts.append(features.float())
        if self.coordinates:
            coordinates = cast(torch.Tensor, self.coordinate_planes)
            parts.append(coordinates.unsqueeze(0).expand(planes.shape[0], -1, -1, -1))
        return torch.cat(parts, dim=1) if len(parts) > 1 else planes

    def forward(self, grid: torch.Tensor, features: torch.Tensor | None = None) -> torch.Tensor:
        """Action values ``(B, rows * cols)`` (or ``(rows * cols,)`` for one unbatched grid)."""
        unbatched = grid.dim() == 2
        batch = grid.unsqueeze(0) if unbatched else grid
        if features is not None and unbatched:
            features = features.unsqueeze(0)
        inputs = self.encode(batch, features)
        output = self.body(inputs)
        if self.skip is not None:
            start = STATE_LEVELS if self.encoding == "one_hot" else 1
            output = output + self.skip(inputs[:, start:start + self.features])
        values: torch.Tensor = output.flatten(1)
        return values[0] if unbatched else values
