"""BEVFormer, single frame (Li et al., ECCV 2022, without its temporal self-attention), as a GV stream.

Learned BEV queries on the grid coarsened by ``queries_stride`` (with a learned positional
embedding). Each query owns a pillar of reference points (its cell centre at every height of
``heights``), projected into every camera with the batch's K and ``ego_T_cam``. Spatial
cross-attention: per head, learned offsets (in feature pixels) around each projected reference
point and learned attention weights (softmax over the pillar's points x offsets) sample the
camera's 1/16 feature map with ``grid_sample`` (pure PyTorch, runs on the CPU); reference points
that fall outside an image or behind it contribute nothing; the result is averaged over the
cameras the query hits (``V_hit`` in the paper) and added to the query (residual + LayerNorm), then
an FFN. ``layers`` such layers; the query map is upsampled to the intermediate grid.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from bimapper.config import BEVFormerConfig
from bimapper.geometry import BEVGrid, invert_transform
from bimapper.geometry.views import ego_points_to_image
from bimapper.models.baselines import feature_intrinsics
from bimapper.models.encoder import ImageEncoder
from bimapper.models.gv import camera_features

__all__ = ["BEVFormerStream", "SpatialCrossAttention"]


class SpatialCrossAttention(nn.Module):
    """One encoder layer: deformable spatial cross-attention from BEV queries to camera features, FFN."""

    def __init__(self, channels: int, heights: int, points: int, heads: int, ffn_ratio: int) -> None:
        super().__init__()
        assert channels % heads == 0, f"channels {channels} must divide into {heads} heads"
        self.heads, self.z, self.p = heads, heights, points
        self.offsets = nn.Linear(channels, heads * heights * points * 2)
        self.weights = nn.Linear(channels, heads * heights * points)
        self.value = nn.Conv2d(channels, channels, 1)
        self.proj = nn.Linear(channels, channels)
        self.norm1 = nn.LayerNorm(channels)
        self.ffn = nn.Sequential(
            nn.Linear(channels, ffn_ratio * channels), nn.ReLU(inplace=True), nn.Linear(ffn_ratio * channels, channels)
        )
        self.norm2 = nn.LayerNorm(channels)
        # Deformable-DETR-style start: offsets fan out around each reference point, uniform weights
        nn.init.zeros_(self.offsets.weight)
        angle = torch.arange(heads * heights * points, dtype=torch.float32) * (2 * math.pi / (heads * points))
        radius = (torch.arange(points, dtype=torch.float32) + 1).repeat(heads * heights)
        with torch.no_grad():
            self.offsets.bias.copy_(torch.stack([angle.cos(), angle.sin()], -1).mul(radius[:, None]).flatten())
        nn.init.zeros_(self.weights.weight)
        nn.init.zeros_(self.weights.bias)

    def attend(self, query: torch.Tensor, feat: torch.Tensor, ref: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        """The image term of every query.

        Args:
            query: ``(B, Q, C)`` (with positional embedding); feat: ``(B, N, C, h, w)``.
            ref: ``(B, N, Q, Z, 2)`` reference points as ``grid_sample`` coordinates over ``feat``.
            valid: ``(B, N, Q, Z)`` the reference point projects inside that image.
        Returns:
            ``(B, Q, C)``, exactly 0 for a query whose points fall in no image.
        """
        b, n, c, h, w = feat.shape
        q, heads, z, p = query.shape[1], self.heads, self.z, self.p
        off = self.offsets(query).view(b, q, heads, z, p, 2) * query.new_tensor([2.0 / w, 2.0 / h])
        attn = self.weights(query).view(b, q, heads, z * p).softmax(-1).view(b, q, heads, z, p)
        loc = ref.view(b, n, q, 1, z, 1, 2) + off.view(b, 1, q, heads, z, p, 2)  # (B, N, Q, H, Z, P, 2)
        loc = loc.permute(0, 1, 3, 2, 4, 5, 6).reshape(b * n * heads, q, z * p, 2)
        value = self.value(feat.flatten(0, 1)).reshape(b * n * heads, c // heads, h, w)
        sampled = F.grid_sample(value, loc.to(value.dtype), align_corners=False, padding_mode="zeros")
        sampled = sampled.view(b, n, heads, c // heads, q, z, p)
        weight = attn.permute(0, 2, 1, 3, 4).unsqueeze(1).unsqueeze(3)  # (B, 1, H, 1, Q, Z, P)
        mask = valid.to(sampled.dtype).view(b, n, 1, 1, q, z, 1)
        per_camera = (sampled * weight * mask).sum(dim=(-1, -2))  # (B, N, H, C/H, Q)
        hits = valid.any(-1).to(sampled.dtype)  # (B, N, Q)
        out = per_camera.reshape(b, n, c, q).sum(1) / hits.sum(1).clamp_min(1.0).unsqueeze(1)  # (B, C, Q)
        return out.transpose(1, 2)

    def forward(
        self, query: torch.Tensor, pos: torch.Tensor, feat: torch.Tensor, ref: torch.Tensor, valid: torch.Tensor
    ) -> torch.Tensor:
        x = self.norm1(query + self.proj(self.attend(query + pos, feat, ref, valid)))
        return self.norm2(x + self.ffn(x))


class BEVFormerStream(nn.Module):
    """Batch -> ego features ``(B, C, Y/2, X/2)`` by single-frame BEVFormer spatial cross-attention."""

    def __init__(self, encoder: ImageEncoder, channels: int, grid: BEVGrid, cfg: BEVFormerConfig, heads: int = 4):
        super().__init__()
        self.encoder = encoder
        self.query_grid, self.mid_grid = grid.scaled(cfg.queries_stride), grid.scaled(2)
        nq = self.query_grid.shape[0] * self.query_grid.shape[1]
        self.queries = nn.Parameter(torch.randn(nq, channels) * 0.02)
        self.pos = nn.Parameter(torch.randn(nq, channels) * 0.02)
        self.register_buffer("heights", torch.tensor(cfg.heights, dtype=torch.float32), persistent=False)
        self.layers = nn.ModuleList(
            SpatialCrossAttention(channels, len(cfg.heights), cfg.points, heads, cfg.ffn_ratio)
            for _ in range(cfg.layers)
        )

    def reference_points(self, device: torch.device | None = None) -> torch.Tensor:
        """``(Q, Z, 3)`` ego pillar points: every query cell centre at every height."""
        xy = self.query_grid.cell_centres(device=device).reshape(-1, 1, 2)
        q, z = xy.shape[0], len(self.heights)
        return torch.cat([xy.expand(q, z, 2), self.heights.to(device).view(1, z, 1).expand(q, z, 1)], -1)

    def project(
        self, intrinsics: torch.Tensor, ego_T_cam: torch.Tensor, feat_hw: tuple[int, int]
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Reference points in every camera: grid ``(B, N, Q, Z, 2)`` and valid ``(B, N, Q, Z)``."""
        ref = self.reference_points(intrinsics.device)
        q, z = ref.shape[:2]
        _, grid, valid = ego_points_to_image(ref.reshape(-1, 3), invert_transform(ego_T_cam), intrinsics, feat_hw)
        b, n = intrinsics.shape[:2]
        return grid.view(b, n, q, z, 2), valid.view(b, n, q, z)

    def forward(self, batch: dict) -> torch.Tensor:
        feat = camera_features(self.encoder, batch["images"])  # (B, N, C, h, w) at 1/16
        b, _, c, h, w = feat.shape
        k = feature_intrinsics(batch["intrinsics"], batch["images"].shape[-2:], (h, w))
        ref, valid = self.project(k, batch["ego_T_cam"].float(), (h, w))
        # a copy, not a view: views of parameters made under no_grad break torch's module tracker
        query = self.queries.unsqueeze(0).repeat(b, 1, 1)
        for layer in self.layers:
            query = layer(query, self.pos, feat, ref, valid)
        x = query.transpose(1, 2).reshape(b, c, *self.query_grid.shape)
        return F.interpolate(x, size=self.mid_grid.shape, mode="bilinear", align_corners=False)
