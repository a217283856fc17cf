"""BEV decoder: a ResNet-18-style trunk (stem without max-pool + layers 1-3) and a skip-up path.

Built from torchvision's ``BasicBlock`` with configurable widths (the paper uses 64 / 128 / 256
and a 256 / 128 up path; CPU presets scale them down). The ResNet part (stem, layers 1-3) is
initialised as torchvision initialises ResNet-18 with ``zero_init_residual`` (Kaiming fan-out
convs, zero last BN of every residual block); the up path and the head keep PyTorch's default
init, as the released code does (Kaiming fan-out there made the initial logits' std about 5).
Output: logits at the full BEV grid.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn
from torchvision.models.resnet import BasicBlock, conv1x1

from bimapper.config import DecoderConfig
from bimapper.models.encoder import ConvBNReLU

__all__ = ["BEVDecoder"]


def _layer(cin: int, cout: int, stride: int) -> nn.Sequential:
    down = None
    if stride != 1 or cin != cout:
        down = nn.Sequential(conv1x1(cin, cout, stride), nn.BatchNorm2d(cout))
    return nn.Sequential(BasicBlock(cin, cout, stride, down), BasicBlock(cout, cout))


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

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        size = x.shape[-2:]
        assert size[0] % 8 == 0 and size[1] % 8 == 0, f"BEV sides must be divisible by 8, got {tuple(size)}"
        x1 = self.layer1(self.stem(x))  # 1/2
        x3 = self.layer3(self.layer2(x1))  # 1/8
        x = F.interpolate(x3, size=x1.shape[-2:], mode="bilinear", align_corners=False)
        x = self.up1(torch.cat([x, x1], dim=1))
        x = F.interpolate(x, size=size, mode="bilinear", align_corners=False)
        return self.head(self.up2(x))
