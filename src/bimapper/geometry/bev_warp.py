"""Moving a BEV state from the previous ego frame into the current one (temporal memory, issue 36).

A BEV state ``(B, C, Y, X)`` lives on a :class:`~bimapper.geometry.BEVGrid` of the ego frame at the
time it was made. Between two frames the ego moved by the relative pose ``prev_T_cur``; the full
SE(3) is reduced to the ground plane as the map ground truth is (yaw about the vertical and the
x, y translation: :class:`~bimapper.geometry.FlatPose`; pitch, roll and height dropped). Each
current cell centre is mapped into the previous frame and the previous state is read there
bilinearly (one ``grid_sample``); a cell is **valid** when its point lies within the previous
grid's cell centres (all four bilinear taps are real cells), otherwise its value is 0 and it is
marked invalid: the part of the current grid the previous one never covered.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from bimapper.geometry.grids import BEVGrid

__all__ = ["flat_relative_pose", "warp_bev"]


def _flat(global_T_ego: torch.Tensor) -> torch.Tensor:
    """``(B, 3, 3)`` homogeneous 2-D yaw-only pose of ``(B, 4, 4)`` poses (float64)."""
    p = global_T_ego.double()
    yaw = torch.atan2(p[:, 1, 0], p[:, 0, 0])
    c, s = torch.cos(yaw), torch.sin(yaw)
    out = torch.zeros(p.shape[0], 3, 3, dtype=torch.float64, device=p.device)
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = c, -s, s, c
    out[:, 0, 2], out[:, 1, 2], out[:, 2, 2] = p[:, 0, 3], p[:, 1, 3], 1.0
    return out


def flat_relative_pose(global_T_prev: torch.Tensor, global_T_cur: torch.Tensor) -> torch.Tensor:
    """``prev_T_cur`` in the ground plane, ``(B, 3, 3)`` float64, from two ``(B, 4, 4)`` poses."""
    return torch.linalg.solve(_flat(global_T_prev), _flat(global_T_cur))


def warp_bev(state: torch.Tensor, prev_T_cur: torch.Tensor, grid: BEVGrid) -> tuple[torch.Tensor, torch.Tensor]:
    """The previous state ``(B, C, Y, X)`` seen from the current ego frame, and ``valid (B, 1, Y, X)``
    bool (module docstring). ``prev_T_cur``: ``(B, 3, 3)`` from :func:`flat_relative_pose`."""
    b, _, ny, nx = state.shape
    assert (ny, nx) == grid.shape, f"state {tuple(state.shape)} is not on the grid {grid.shape}"
    centres = grid.cell_centres(torch.float64, state.device).reshape(-1, 2)  # (Y X, 2) current frame
    homo = torch.cat([centres, torch.ones_like(centres[:, :1])], -1)
    prev = torch.einsum("bij,pj->bpi", prev_T_cur.to(state.device, torch.float64), homo)[..., :2]
    (x0, x1, rx), (y0, y1, ry) = grid.xbound, grid.ybound
    u = (prev[..., 0] - x0) / (x1 - x0) * 2 - 1  # align_corners=False: cell centres at -1 + (2 j + 1) / X
    v = (prev[..., 1] - y0) / (y1 - y0) * 2 - 1
    sample = torch.stack([u, v], -1).reshape(b, ny, nx, 2).to(state.dtype)
    warped = F.grid_sample(state, sample, mode="bilinear", padding_mode="zeros", align_corners=False)
    eps = 1e-6
    inside = (
        (prev[..., 0] >= x0 + rx / 2 - eps)
        & (prev[..., 0] <= x1 - rx / 2 + eps)
        & (prev[..., 1] >= y0 + ry / 2 - eps)
        & (prev[..., 1] <= y1 - ry / 2 + eps)
    )
    valid = inside.reshape(b, 1, ny, nx)
    return warped * valid.to(warped.dtype), valid
