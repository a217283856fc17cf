"""Image encoder: a timm trunk (``features_only``) with top-down fusion to C channels.

The stride-16 and stride-32 trunk features are fused top-down (upsample x2, concat,
2 x (3x3 conv-BN-ReLU)) into C channels at 1/16; further top-down steps give C channels at 1/8
and 1/4 when asked for (the LV stream uses all three levels, the GV stream only 1/16, and what is
not used is not computed).
"""

from __future__ import annotations

import os
from pathlib import Path

import timm
import torch
import torch.nn.functional as F
from torch import nn

from bimapper.config import EncoderConfig
from bimapper.errors import ConfigError

__all__ = ["ImageEncoder", "ConvBNReLU", "create_trunk", "normalise_images", "WeightsUnavailableError"]

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


class WeightsUnavailableError(ConfigError):
    """Pretrained weights were asked for but cannot be loaded."""


def normalise_images(images: torch.Tensor) -> torch.Tensor:
    """uint8 or [0, 1] float images ``(..., 3, H, W)`` -> ImageNet-normalised float."""
    x = images.float() / 255.0 if images.dtype == torch.uint8 else images
    mean = x.new_tensor(IMAGENET_MEAN).view(3, 1, 1)
    std = x.new_tensor(IMAGENET_STD).view(3, 1, 1)
    return (x - mean) / std


class ConvBNReLU(nn.Sequential):
    """k x k conv (no bias) -> BatchNorm -> ReLU; ``groups`` > 1 keeps per-group (per-camera) weights."""

    def __init__(self, cin: int, cout: int, kernel: int = 3, groups: int = 1) -> None:
        super().__init__(
            nn.Conv2d(cin, cout, kernel, padding=kernel // 2, bias=False, groups=groups),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
        )


class _TopDown(nn.Module):
    """Upsample the coarse map x2, concat the finer trunk map, 2 x (3x3 conv-BN-ReLU)."""

    def __init__(self, c_coarse: int, c_fine: int, cout: int) -> None:
        super().__init__()
        self.convs = nn.Sequential(ConvBNReLU(c_coarse + c_fine, cout), ConvBNReLU(cout, cout))

    def forward(self, coarse: torch.Tensor, fine: torch.Tensor) -> torch.Tensor:
        up = F.interpolate(coarse, size=fine.shape[-2:], mode="bilinear", align_corners=False)
        return self.convs(torch.cat([up, fine], dim=1))


def create_trunk(cfg: EncoderConfig) -> nn.Module:
    """The timm trunk of ``cfg`` (``features_only``, strides 4, 8, 16, 32), with its weights when ``pretrained``."""
    indices = (1, 2, 3, 4)  # strides 4, 8, 16, 32
    extra = {"drop_path_rate": cfg.drop_path_rate} if cfg.drop_path_rate else {}
    if not cfg.pretrained:
        return timm.create_model(cfg.name, pretrained=False, features_only=True, out_indices=indices, **extra)
    how = (
        f"Supply them with model.encoder.weights_path=/path/to/{cfg.name}.pth (a timm state dict or .safetensors "
        f"file, e.g. saved from timm.create_model('{cfg.name}', pretrained=True) on a machine with internet), "
        "or place them in the Hugging Face cache (HF_HOME), or set model.encoder.pretrained=false."
    )
    if cfg.weights_path is not None:
        path = Path(cfg.weights_path).expanduser()
        if not path.is_file():
            raise WeightsUnavailableError(f"model.encoder.weights_path: no such file '{path}'. {how}")
        overlay = {"file": str(path)}
    else:
        overlay = None
    try:
        return timm.create_model(
            cfg.name,
            pretrained=True,
            features_only=True,
            out_indices=indices,
            pretrained_cfg_overlay=overlay,
            **extra,
        )
    except Exception as exc:  # network, cache or format errors all mean the same to a user
        offline = " (HF_HUB_OFFLINE is set)" if os.environ.get("HF_HUB_OFFLINE") else ""
        raise WeightsUnavailableError(
            f"model.encoder.pretrained: ImageNet weights for '{cfg.name}' could not be loaded{offline}: "
            f"{type(exc).__name__}: {exc}. {how}"
        ) from exc


class ImageEncoder(nn.Module):
    """Trunk + top-down fusion. ``forward(images (B', 3, H, W))`` -> list of C-channel maps.

    Returns ``[1/16]``, or ``[1/16, 1/8, 1/4]`` with ``multiscale``. Image sides must be
    divisible by 32.
    """

    def __init__(self, cfg: EncoderConfig, channels: int, multiscale: bool = False) -> None:
        super().__init__()
        self.trunk = create_trunk(cfg)
        c4, c8, c16, c32 = self.trunk.feature_info.channels()
        self.fuse16 = _TopDown(c32, c16, channels)
        self.fuse8 = _TopDown(channels, c8, channels) if multiscale else None
        self.fuse4 = _TopDown(channels, c4, channels) if multiscale else None

    def forward(self, images: torch.Tensor) -> list[torch.Tensor]:
        assert images.dim() == 4 and images.shape[-1] % 32 == 0 and images.shape[-2] % 32 == 0, images.shape
        x4, x8, x16, x32 = self.trunk(images)
        out = [self.fuse16(x32, x16)]
        if self.fuse8 is not None:
            out.append(self.fuse8(out[0], x8))
            out.append(self.fuse4(out[1], x4))
        return out
