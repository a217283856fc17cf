"""BEV decoder: a ResNet-18-style trunk (stem without max-pool + layers 1-3) and a skip-up path.

Built from torchvision's ``BasicBlock`` with configurable widths (the paper uses 64 / 128 / 256
and a 256 / 128 up path; CPU presets scale them down). The ResNet part (stem, layers 1-3) is
initialised as torchvision initialises ResNet-18 with ``zero_init_residual`` (Kaiming fan-out
convs, zero last BN of every residual block); the up path and the head keep PyTorch's default
init, as the released code does (Kaiming fan-out there made the initial logits' std about 5).
Output: logits at the full BEV grid. :meth:`BEVDecoder.trunk` and :meth:`BEVDecoder.up` split the
forward so HDMapNet's vector heads (:class:`bimapper.models.vector_heads.VectorHeads`) grow their
own up paths from the same trunk.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn
from torchvision.models.resnet import BasicBlock, conv1x1

from bimapper.config import DecoderConfig
from bimapper.models.encoder import ConvBNReLU

__all__ = ["BEVDecoder", "UpPath", "up_path"]


def _layer(cin: int, cout: int, stride: int) -> nn.Sequential:
    down = None
    if stride != 1 or cin != cout:
        down = nn.Sequential(conv1x1(cin, cout, stride), nn.BatchNorm2d(cout))
    return nn.Sequential(BasicBlock(cin, cout, stride, down), BasicBlock(cout, cout))


class UpPath(nn.Module):
    """The decoder's skip-up path and 1 x 1 head: trunk features at 1/2 and 1/8 -> ``cout`` channels at
    the full grid (concatenate the upsampled 1/8 with the 1/2, two 3 x 3 convs, upsample, one more)."""

    def __init__(self, w1: int, w3: int, up_channels: tuple[int, int], cout: int) -> None:
        super().__init__()
        u1, u2 = up_channels
        self.up1 = nn.Sequential(ConvBNReLU(w3 + w1, u1), ConvBNReLU(u1, u1))
        self.up2 = ConvBNReLU(u1, u2)
        self.head = nn.Conv2d(u2, cout, 1)

    def forward(self, x1: torch.Tensor, x3: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
        return up_path(self, x1, x3, size)


def up_path(m: nn.Module, x1: torch.Tensor, x3: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """The up path of a module holding ``up1``, ``up2`` and ``head`` (the decoder or an :class:`UpPath`)."""
    x = F.interpolate(x3, size=x1.shape[-2:], mode="bilinear", align_corners=False)
    x = m.up1(torch.cat([x, x1], dim=1))
    x = F.interpolate(x, size=size, mode="bilinear", align_corners=False)
    return m.head(m.up2(x))


class BEVDecoder(nn.Module):
    """``(B, Cin, Y, X)`` ego features -> ``(B, K, Y, X)`` logits; Y and X divisible by 8."""

    def __init__(self, cin: int, num_classes: int, cfg: DecoderConfig) -> None:
        super().__init__()
        w1, w2, w3 = cfg.widths
        u1, u2 = cfg.up_channels
        self.stem = nn.Sequential(
            nn.Conv2d(cin, w1, 7, stride=2, padding=3, bias=False), nn.BatchNorm2d(w1), nn.ReLU(inplace=True)
        )
        self.layer1 = _layer(w1, w1, 1)
        self.layer2 = _layer(w1, w2, 2)
        self.layer3 = _layer(w2, w3, 2)
        self.up1 = nn.Sequential(ConvBNReLU(w3 + w1, u1), ConvBNReLU(u1, u1))
        self.up2 = ConvBNReLU(u1, u2)
        self.head = nn.Conv2d(u2, num_classes, 1)
        for m in [*self.stem.modules(), *self.layer1.modules(), *self.layer2.modules(), *self.layer3.modules()]:
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, BasicBlock):
                nn.init.zeros_(m.bn2.weight)  # zero-init residual: each block starts as identity

    def trunk(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(B, Cin, Y, X)`` -> trunk features at 1/2 ``(B, w1, Y/2, X/2)`` and 1/8 ``(B, w3, Y/8, X/8)``."""
        size = x.shape[-2:]
        assert size[0] % 8 == 0 and size[1] % 8 == 0, f"BEV sides must be divisible by 8, got {tuple(size)}"
        x1 = self.layer1(self.stem(x))  # 1/2
        return x1, self.layer3(self.layer2(x1))  # 1/8

    def up(self, x1: torch.Tensor, x3: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
        """Trunk features -> ``(B, K, *size)`` logits."""
        return up_path(self, x1, x3, size)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x1, x3 = self.trunk(x)
        return self.up(x1, x3, tuple(x.shape[-2:]))
