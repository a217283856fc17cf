"""Rotations and 4x4 rigid transforms, batched over any leading axes.

Naming: ``a_T_b`` maps points from frame ``b`` to frame ``a`` (docs/conventions.md). Every
function takes its device and dtype from its inputs and works in float32 and float64.
"""

from __future__ import annotations

import torch

__all__ = [
    "quaternion_to_rotation",
    "rotation_to_quaternion",
    "rotation_from_euler",
    "make_transform",
    "invert_transform",
    "compose",
    "apply_transform",
    "to_homogeneous",
]


def quaternion_to_rotation(q_wxyz: torch.Tensor) -> torch.Tensor:
    """Unit quaternion (w, x, y, z) -> rotation matrix.

    Args:
        q_wxyz: ``(..., 4)`` quaternion, scalar first (the nuScenes / pyquaternion order).
            It is normalised first, so a slightly non-unit input still gives a rotation.
    Returns:
        ``(..., 3, 3)`` rotation ``R`` with ``R @ v`` rotating ``v`` by ``q``.
    """
    if q_wxyz.shape[-1] != 4:
        raise ValueError(f"quaternion must have a last axis of 4 (w, x, y, z), got {tuple(q_wxyz.shape)}")
    q = q_wxyz / torch.linalg.vector_norm(q_wxyz, dim=-1, keepdim=True)
    w, x, y, z = q.unbind(-1)
    rows = [
        1 - 2 * (y * y + z * z),
        2 * (x * y - w * z),
        2 * (x * z + w * y),
        2 * (x * y + w * z),
        1 - 2 * (x * x + z * z),
        2 * (y * z - w * x),
        2 * (x * z - w * y),
        2 * (y * z + w * x),
        1 - 2 * (x * x + y * y),
    ]
    return torch.stack(rows, dim=-1).reshape(*q.shape[:-1], 3, 3)


def rotation_to_quaternion(rotation: torch.Tensor) -> torch.Tensor:
    """Rotation matrix -> unit quaternion (w, x, y, z) with w >= 0.

    Args:
        rotation: ``(..., 3, 3)`` proper rotation matrices.
    Returns:
        ``(..., 4)`` quaternions; ``quaternion_to_rotation`` of the result gives ``rotation`` back.
    """
    r = rotation
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    # Four candidate magnitudes; the largest is numerically safe to divide by (Shepperd's method).
    four_sq = torch.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], dim=-1)
    pick = four_sq.argmax(dim=-1, keepdim=True)
    big = 0.5 * torch.sqrt(four_sq.gather(-1, pick).clamp_min(0)).squeeze(-1)
    d = 4 * big
    zyx = r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]
    cands = torch.stack(
        [
            torch.stack([big, zyx[0] / d, zyx[1] / d, zyx[2] / d], -1),
            torch.stack([zyx[0] / d, big, (r[..., 0, 1] + r[..., 1, 0]) / d, (r[..., 0, 2] + r[..., 2, 0]) / d], -1),
            torch.stack([zyx[1] / d, (r[..., 0, 1] + r[..., 1, 0]) / d, big, (r[..., 1, 2] + r[..., 2, 1]) / d], -1),
            torch.stack([zyx[2] / d, (r[..., 0, 2] + r[..., 2, 0]) / d, (r[..., 1, 2] + r[..., 2, 1]) / d, big], -1),
        ],
        dim=-2,
    )
    q = cands.gather(-2, pick.unsqueeze(-1).expand(*pick.shape[:-1], 1, 4)).squeeze(-2)
    q = torch.where(q[..., :1] < 0, -q, q)
    return q / torch.linalg.vector_norm(q, dim=-1, keepdim=True)


def rotation_from_euler(yaw: torch.Tensor, pitch: torch.Tensor, roll: torch.Tensor) -> torch.Tensor:
    """Z-Y-X (yaw, pitch, roll) angles in radians -> rotation ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``.

    Args:
        yaw, pitch, roll: broadcastable tensors of angles about z, y and x (right-handed).
    Returns:
        ``(..., 3, 3)`` rotation matrices.
    """
    yaw, pitch, roll = torch.broadcast_tensors(yaw, pitch, roll)
    cy, sy, cp, sp, cr, sr = yaw.cos(), yaw.sin(), pitch.cos(), pitch.sin(), roll.cos(), roll.sin()
    rows = [
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    ]
    return torch.stack(rows, dim=-1).reshape(*yaw.shape, 3, 3)


def make_transform(rotation: torch.Tensor, translation: torch.Tensor) -> torch.Tensor:
    """Build ``a_T_b`` from ``a_R_b`` ``(..., 3, 3)`` and the origin of b in a ``(..., 3)`` -> ``(..., 4, 4)``."""
    if rotation.shape[-2:] != (3, 3) or translation.shape[-1] != 3:
        raise ValueError(
            f"expected rotation (..., 3, 3) and translation (..., 3), got {tuple(rotation.shape)} "
            f"and {tuple(translation.shape)}"
        )
    batch = torch.broadcast_shapes(rotation.shape[:-2], translation.shape[:-1])
    out = torch.zeros(*batch, 4, 4, dtype=rotation.dtype, device=rotation.device)
    out[..., :3, :3] = rotation
    out[..., :3, 3] = translation
    out[..., 3, 3] = 1
    return out


def invert_transform(a_T_b: torch.Tensor) -> torch.Tensor:
    """Exact inverse of a rigid transform: ``(..., 4, 4)`` ``a_T_b`` -> ``b_T_a`` (R^T, -R^T t)."""
    rot_t = a_T_b[..., :3, :3].transpose(-1, -2)
    trans = -(rot_t @ a_T_b[..., :3, 3:4]).squeeze(-1)
    return make_transform(rot_t, trans)


def compose(*transforms: torch.Tensor) -> torch.Tensor:
    """``compose(a_T_b, b_T_c, ...)`` -> ``a_T_c``: the matrix product left to right, broadcast."""
    if not transforms:
        raise ValueError("compose needs at least one transform")
    out = transforms[0]
    for t in transforms[1:]:
        out = out @ t
    return out


def to_homogeneous(points: torch.Tensor) -> torch.Tensor:
    """``(..., D)`` points -> ``(..., D + 1)`` with a trailing 1."""
    return torch.cat([points, torch.ones_like(points[..., :1])], dim=-1)


def apply_transform(a_T_b: torch.Tensor, points_b: torch.Tensor) -> torch.Tensor:
    """Map 3-D points from frame b to frame a.

    Args:
        a_T_b: ``(..., 4, 4)`` rigid transform.
        points_b: ``(..., P, 3)`` points in frame b; leading axes broadcast against ``a_T_b``'s.
    Returns:
        ``(..., P, 3)`` the same points in frame a (``R p + t``).
    """
    rot = a_T_b[..., :3, :3]
    trans = a_T_b[..., :3, 3]
    return points_b @ rot.transpose(-1, -2) + trans.unsqueeze(-2)
