"""The two small networks of the learned rope perception, in plain torch (torchvision does not import here).

- :class:`UNet`: a U-Net encoder-decoder (Ronneberger et al.): 3x3 convolutions with batch norm,
  stride-2 downsampling, bilinear upsampling with skip connections. ``out_stride`` 1 gives a
  per-pixel output (the rope mask's logit); ``out_stride`` 4 stops the decoder at a quarter of the
  input resolution, the output grid of a CenterNet-style detector (Zhou et al., "Objects as Points").
- :func:`segmentation_net` (1 channel: the cable-mask logit) and :func:`endpoint_net` (3 channels:
  the end-point heatmap logit and the sub-cell offset ``(du, dv)`` of the end point from the cell's
  centre, in cells).
- :class:`RopeNet`: both in one network for a CPU budget (the shipped one): a U-Net whose finest
  scale is half the input's (a stride-2 stem, as LR-ASPP and Fast-SCNN downsample first), the
  end-point head on its decoder's stride-4 features, the mask head at stride 2, upsampled and
  refined at full resolution by two small convolutions that also see the image (so a thin cable's
  edges come from the pixels, not from the coarse logits). One pass gives the mask and the ends.

Inputs are RGB in ``[0, 1]``, ``(N, 3, H, W)`` with ``H`` and ``W`` divisible by ``2 ** (len(widths) - 1)``.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import torch
from torch import nn
from torch.nn import functional

__all__ = ["RopeNet", "RopeNetwork", "UNet", "endpoint_net", "endpoint_stride", "heads", "segmentation_net"]

_MEAN = (0.485, 0.456, 0.406)
_STD = (0.229, 0.224, 0.225)


def _block(c_in: int, c_out: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
        nn.Conv2d(c_out, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
    )


class UNet(nn.Module):
    """A U-Net with ``len(widths)`` scales; the decoder stops at ``1 / out_stride`` of the input resolution.

    Args:
        widths: channels at each scale, finest first (e.g. ``(16, 32, 64, 96)``: three downsamplings).
        out_channels: channels of the output (logits / regressions).
        out_stride: 1 (full resolution) or a power of two below ``2 ** (len(widths) - 1)``.
    """

    def __init__(self, widths: Sequence[int] = (16, 32, 64, 96), out_channels: int = 1, out_stride: int = 1) -> None:
        super().__init__()
        if len(widths) < 2:
            raise ValueError("a U-Net needs at least two scales")
        levels = len(widths) - 1
        if out_stride < 1 or out_stride & (out_stride - 1) or out_stride >= 2 ** levels:
            raise ValueError(f"out_stride must be a power of two below {2 ** levels}, got {out_stride}")
        self.widths = tuple(int(w) for w in widths)
        self.out_stride = out_stride
        self.mean: torch.Tensor
        self.std: torch.Tensor
        self.register_buffer("mean", torch.tensor(_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(_STD).view(1, 3, 1, 1), persistent=False)
        self.stem = _block(3, self.widths[0])
        self.down = nn.ModuleList(_block(self.widths[i], self.widths[i + 1], stride=2) for i in range(levels))
        stop = out_stride.bit_length() - 1  # the decoder's last scale
        self.up = nn.ModuleList(_block(self.widths[i + 1] + self.widths[i], self.widths[i])
                                for i in reversed(range(stop, levels)))
        self.head = nn.Conv2d(self.widths[stop], out_channels, 1)

    @property
    def multiple(self) -> int:
        """Input sides must be multiples of this."""
        return int(2 ** (len(self.widths) - 1))

    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        """Logits ``(N, out_channels, H / out_stride, W / out_stride)`` of images ``(N, 3, H, W)`` in ``[0, 1]``."""
        x = (rgb - self.mean) / self.std
        skips = [self.stem(x)]
        for down in self.down:
            skips.append(down(skips[-1]))
        x = skips.pop()
        for up in self.up:
            skip = skips.pop()
            x = functional.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            x = up(torch.cat([x, skip], dim=1))
        return torch.as_tensor(self.head(x))


def segmentation_net(widths: Sequence[int] = (16, 32, 64, 96)) -> UNet:
    """The cable-mask network: one logit per pixel."""
    return UNet(widths, out_channels=1, out_stride=1)


def endpoint_net(widths: Sequence[int] = (16, 32, 64, 96)) -> UNet:
    """The end-point detector: a heatmap logit and a ``(du, dv)`` offset per cell of a stride-4 grid."""
    return UNet(widths, out_channels=3, out_stride=4)


class RopeNet(nn.Module):
    """The cable mask and the end-point detector in one pass (see the module docstring).

    Args:
        widths: channels at each scale, finest (half the input's resolution) first.
        refine: channels of the full-resolution refinement of the mask.
    """

    endpoint_stride = 4

    def __init__(self, widths: Sequence[int] = (16, 32, 64, 96), refine: int = 8) -> None:
        super().__init__()
        if len(widths) < 3:
            raise ValueError("a RopeNet needs at least three scales (its end-point head works at stride 4)")
        self.widths = tuple(int(w) for w in widths)
        self.refine_width = int(refine)
        levels = len(widths) - 1
        self.mean: torch.Tensor
        self.std: torch.Tensor
        self.register_buffer("mean", torch.tensor(_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(_STD).view(1, 3, 1, 1), persistent=False)
        self.stem = _block(3, self.widths[0], stride=2)
        self.down = nn.ModuleList(_block(self.widths[i], self.widths[i + 1], stride=2) for i in range(levels))
        self.up = nn.ModuleList(_block(self.widths[i + 1] + self.widths[i], self.widths[i])
                                for i in reversed(range(levels)))
        self.mask_head = nn.Conv2d(self.widths[0], 1, 1)
        self.endpoint_head = nn.Conv2d(self.widths[1], 3, 1)
        self.refine = nn.Sequential(nn.Conv2d(4, self.refine_width, 3, padding=1, bias=False),
                                    nn.BatchNorm2d(self.refine_width), nn.ReLU(inplace=True),
                                    nn.Conv2d(self.refine_width, 1, 3, padding=1))

    @property
    def multiple(self) -> int:
        """Input sides must be multiples of this."""
        return int(2 ** len(self.widths))

    def forward(self, rgb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The mask logits ``(N, 1, H, W)`` and the end-point output ``(N, 3, H / 4, W / 4)`` of ``(N, 3, H, W)``."""
        image = (rgb - self.mean) / self.std
        skips = [self.stem(image)]
        for down in self.down:
            skips.append(down(skips[-1]))
        x = skips.pop()
        endpoints = None
        for up in self.up:
            skip = skips.pop()
            x = functional.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            x = up(torch.cat([x, skip], dim=1))
            if len(skips) == 1:  # the stride-4 scale
                endpoints = self.endpoint_head(x)
        assert endpoints is not None
        coarse = functional.interpolate(self.mask_head(x), size=rgb.shape[-2:], mode="bilinear", align_corners=False)
        mask = coarse + self.refine(torch.cat([coarse, image], dim=1))
        return torch.as_tensor(mask), torch.as_tensor(endpoints)


RopeNetwork = UNet | RopeNet
"""Any network of the learned rope perception."""


def heads(network: RopeNetwork, rgb: torch.Tensor) -> dict[str, torch.Tensor]:
    """The outputs of any rope network by what they are: ``segmentation`` and/or ``endpoints``."""
    if isinstance(network, RopeNet):
        mask, endpoints = network(rgb)
        return {"segmentation": mask, "endpoints": endpoints}
    output = network(rgb)
    return {"segmentation" if output.shape[1] == 1 else "endpoints": output}


def for_inference(network: RopeNetwork) -> RopeNetwork:
    """A copy of ``network`` for evaluation on a CPU: each batch norm folded into the convolution before it, NHWC.

    Folding (``torch.nn.utils.fusion.fuse_conv_bn_eval``) computes the same function as the network
    in eval mode (to float rounding, about 1e-5 of the logits) with one layer fewer per pair, and
    the channels-last memory format takes oneDNN's faster convolutions (about 10-15 % here).
    """
    from torch.nn.utils.fusion import fuse_conv_bn_eval

    folded = copy.deepcopy(network).eval()
    for module in folded.modules():
        if not isinstance(module, nn.Sequential):
            continue
        layers = list(module)
        for index in range(len(layers) - 1):
            conv, norm = layers[index], layers[index + 1]
            if isinstance(conv, nn.Conv2d) and isinstance(norm, nn.BatchNorm2d):
                module[index] = fuse_conv_bn_eval(conv, norm)
                module[index + 1] = nn.Identity()
    return folded.to(memory_format=torch.channels_last)  # type: ignore[call-overload, no-any-return]


def endpoint_stride(network: RopeNetwork) -> int:
    """Input pixels per cell of the network's end-point grid."""
    return RopeNet.endpoint_stride if isinstance(network, RopeNet) else network.out_stride
