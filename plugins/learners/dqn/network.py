"""The DQN's network: a fully convolutional map from the state grid to one Q-value per cell (paper Fig. 6).

Input: a batch of state grids ``(B, rows, cols)`` with values 0..3 (s_t = 2 M_g_t + M_g*, Eq. 1),
encoded as four one-hot channels or as one channel s / 3. Then ``conv_layers - 1`` blocks of a
'same'-padded convolution, spatial batch normalisation and ReLU, and a last convolution to one
channel: the Q-value map phi_Q(s_t) of the grid's size, flattened to ``rows * cols`` action values
in row-major order (action ``a = i * cols + j`` is cell ``(i, j)``).
"""

from __future__ import annotations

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
        in_channels = STATE_LEVELS if config.encoding == "one_hot" else 1
        layers: list[nn.Module] = []
        padding = config.kernel_size // 2
        for _ in range(config.conv_layers - 1):
            layers.append(nn.Conv2d(in_channels, config.channels, config.kernel_size, padding=padding,
                                    bias=not config.batch_norm))
            if config.batch_norm:
                layers.append(nn.BatchNorm2d(config.channels))
            layers.append(nn.ReLU())
            in_channels = config.channels
        layers.append(nn.Conv2d(in_channels, 1, config.kernel_size, padding=padding))
        self.body = nn.Sequential(*layers)

    def encode(self, grid: torch.Tensor) -> torch.Tensor:
        """The network input ``(B, C, rows, cols)`` of state grids ``(B, rows, cols)``."""
        if self.encoding == "one_hot":
            levels = grid.long().clamp(0, STATE_LEVELS - 1)
            return nn.functional.one_hot(levels, STATE_LEVELS).permute(0, 3, 1, 2).float()
        return (grid.float() / float(STATE_LEVELS - 1)).unsqueeze(1)

    def forward(self, grid: torch.Tensor) -> torch.Tensor:
        """Action values ``(B, rows * cols)`` (or ``(rows * cols,)`` for one unbatched grid)."""
        unbatched = grid.dim() == 2
        batch = grid.unsqueeze(0) if unbatched else grid
        values: torch.Tensor = self.body(self.encode(batch)).flatten(1)
        return values[0] if unbatched else values
