"""Geometry of the baselines' view transforms (IPM(CB), LSS, HDMapNet, BEVFormer), batched.

* :func:`ego_points_to_image`: ego points -> where each camera sees them (``grid_sample``
  coordinates over a feature map) and whether it does (IPM(CB) at z = 0, BEVFormer's pillars).
* :func:`frustum_points`: every feature pixel lifted at every depth bin into the ego frame (LSS).
* :func:`ego_ground_to_camera_xz`: an ego ground point's (x_c, z_c) in a camera frame, the
  camera-frame top-down coordinates of HDMapNet's view transformer.

Frames: ego (x forward, y left, z up), camera (OpenCV: x right, y down, z forward); pixels with
integer = pixel centre. Leading axes (e.g. ``(B, N)``) broadcast between points and transforms.
"""

from __future__ import annotations

import torch

from bimapper.geometry.camera import pixels_to_grid_sample, project, unproject
from bimapper.geometry.transforms import apply_transform

__all__ = ["ego_points_to_image", "frustum_points", "ego_ground_to_camera_xz"]


def ego_points_to_image(
    points_ego: torch.Tensor, cam_T_ego: torch.Tensor, intrinsics: torch.Tensor, size_hw: tuple[int, int]
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Project ego points into cameras.

    Args:
        points_ego: ``(..., P, 3)`` ego points, metres.
        cam_T_ego: ``(..., 4, 4)`` ego -> camera.
        intrinsics: ``(..., 3, 3)`` K of the (feature) image sampled, ``size_hw`` = its (H, W).
    Returns:
        pixels ``(..., P, 2)`` (u, v); grid ``(..., P, 2)`` for ``grid_sample`` (``align_corners=False``);
        valid ``(..., P)``: in front of the camera and inside the image.
    """
    pixels, in_front = project(apply_transform(cam_T_ego, points_ego), intrinsics)
    grid = pixels_to_grid_sample(pixels, size_hw)
    return pixels, grid, in_front & (grid.abs() <= 1).all(dim=-1)


def frustum_points(
    intrinsics: torch.Tensor, ego_T_cam: torch.Tensor, size_hw: tuple[int, int], depths: torch.Tensor
) -> torch.Tensor:
    """Every pixel centre of an ``size_hw`` (feature) image lifted at every camera depth, in ego.

    Args:
        intrinsics: ``(..., 3, 3)`` K of that image; ego_T_cam: ``(..., 4, 4)``.
        depths: ``(D,)`` camera z of the depth bins, metres.
    Returns:
        ``(..., D, H, W, 3)`` ego points.
    """
    h, w = size_hw
    dtype, device = intrinsics.dtype, intrinsics.device
    v, u = torch.meshgrid(
        torch.arange(h, dtype=dtype, device=device), torch.arange(w, dtype=dtype, device=device), indexing="ij"
    )
    d = depths.to(dtype=dtype, device=device)
    pix = torch.stack([u, v], -1).reshape(1, h * w, 2).expand(len(d), h * w, 2).reshape(-1, 2)  # (D*H*W, 2)
    z = d.view(-1, 1).expand(len(d), h * w).reshape(-1)
    lead = intrinsics.shape[:-2]
    cam = unproject(pix.expand(*lead, -1, 2), z.expand(*lead, -1), intrinsics)
    return apply_transform(ego_T_cam, cam).reshape(*lead, len(d), h, w, 3)


def ego_ground_to_camera_xz(xy_ego: torch.Tensor, cam_T_ego: torch.Tensor) -> torch.Tensor:
    """Ego ground points ``(..., P, 2)`` (z = 0) -> their camera-frame ``(x_c, z_c)`` ``(..., P, 2)``
    (the camera's y_c, its height over the point, is dropped)."""
    ground = torch.cat([xy_ego, torch.zeros_like(xy_ego[..., :1])], dim=-1)
    cam = apply_transform(cam_T_ego, ground)
    return torch.stack([cam[..., 0], cam[..., 2]], dim=-1)
