"""Global-view (GV) stream: per-camera MLPs from the flattened 1/16 feature map to the ego grid.

Paper Eq. 2: for camera n, ``F_n = W2_n relu(W1_n f_n + b1_n) + b2_n`` over the flattened spatial
axis (176 = 8 x 22 -> 5000 -> 5000 = 50 x 100 at the paper config), weights shared across the C
channels and separate per camera; the N results are summed and upsampled x2 to the model's
intermediate grid. This maps pixels straight to the ego grid (VPN-like).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from bimapper.config import GVConfig
from bimapper.geometry import BEVGrid
from bimapper.models.encoder import ImageEncoder, normalise_images

__all__ = ["PerCameraLinear", "GVStream", "camera_features", "per_camera_mlp"]


def camera_features(encoder: ImageEncoder, images: torch.Tensor, level: int = 0) -> torch.Tensor:
    """``images (B, N, 3, H, W)`` -> the encoder's ``level`` map ``(B, N, C, h, w)`` (0: 1/16, 2: 1/4)."""
    b, n = images.shape[:2]
    feat = encoder(normalise_images(images).flatten(0, 1))[level]
    return feat.reshape(b, n, *feat.shape[1:])


def per_camera_mlp(feat: torch.Tensor, fc1: PerCameraLinear, fc2: PerCameraLinear, second_relu: bool) -> torch.Tensor:
    """Each camera's two-layer MLP over the flattened positions of its map, weights shared over the
    channels: ``(B, N, C, h, w)`` -> ``(N, B, C, fout)`` (ReLU between the layers, and after the second
    with ``second_relu``)."""
    b, n, c = feat.shape[:3]
    x = feat.reshape(b, n, c, -1).permute(1, 0, 2, 3).reshape(n, b * c, -1)  # (N, B*C, h*w)
    x = fc2(F.relu(fc1(x)))
    return (F.relu(x) if second_relu else x).reshape(n, b, c, -1)


class PerCameraLinear(nn.Module):
    """N independent ``nn.Linear(fin, fout)`` layers applied as one batched matmul.

    ``forward(x (N, M, fin)) -> (N, M, fout)``; initialised like ``nn.Linear``.
    """

    def __init__(self, cameras: int, fin: int, fout: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(cameras, fin, fout))
        self.bias = nn.Parameter(torch.empty(cameras, 1, fout))
        bound = 1 / math.sqrt(fin)
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


class GVStream(nn.Module):
    """Batch (its ``images (B, N, 3, H, W)`` uint8) -> GV ego features ``(B, C, Y/2, X/2)``; no geometry.

    ``feat_hw`` is the 1/16 feature map size (H/16, W/16); ``grid`` the output BEV grid, whose
    quarter-resolution grid the MLPs produce.
    """

    def __init__(
        self, encoder: ImageEncoder, cameras: int, feat_hw: tuple[int, int], grid: BEVGrid, cfg: GVConfig
    ) -> None:
        super().__init__()
        self.encoder = encoder
        self.cameras = cameras
        self.mlp_hw = grid.scaled(4).shape
        self.out_hw = grid.scaled(2).shape
        fin, fout = feat_hw[0] * feat_hw[1], self.mlp_hw[0] * self.mlp_hw[1]
        hidden = cfg.hidden or fout
        self.fc1 = PerCameraLinear(cameras, fin, hidden)
        self.fc2 = PerCameraLinear(cameras, hidden, fout)
        self.second_relu = cfg.second_relu

    def forward(self, batch: dict) -> torch.Tensor:
        feat = camera_features(self.encoder, batch["images"])  # (B, N, C, h, w)
        b, n, c = feat.shape[:3]
        assert n == self.cameras, f"GV stream built for {self.cameras} cameras, got {n}"
        x = per_camera_mlp(feat, self.fc1, self.fc2, self.second_relu)
        x = x.reshape(n, b, c, *self.mlp_hw).sum(dim=0)  # (B, C, Y/4, X/4)
        return F.interpolate(x, size=self.out_hw, mode="bilinear", align_corners=False)
