"""BEV and camera-plane (ASL) loss terms, honouring the valid masks of the batch."""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["bev_bce", "asl_loss"]


def bev_bce(
    logits: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor | None, pos_weight: float | list[float]
) -> torch.Tensor:
    """BCE-with-logits on every channel (``pos_weight`` on each), mean over valid cells and channels.

    Args:
        logits: ``(B, K, Y, X)``; gt: ``(B, K, Y, X)`` one-hot; valid: ``(B, Y, X)`` bool or None.
    """
    if isinstance(pos_weight, (int, float)):
        weight = logits.new_full((logits.shape[1], 1, 1), float(pos_weight))
    else:
        weight = logits.new_tensor(pos_weight).reshape(-1, 1, 1)
    per = F.binary_cross_entropy_with_logits(logits, gt.to(logits.dtype), pos_weight=weight, reduction="none")
    if valid is None:
        return per.mean()
    mask = valid.unsqueeze(1).to(per.dtype)
    return (per * mask).sum() / (mask.sum() * per.shape[1]).clamp_min(1)


def asl_loss(
    logits: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor | None, kind: str = "ce", pos_weight: float = 2.13
) -> torch.Tensor:
    """Camera-plane loss.

    Args:
        logits: ``(B, N, K, Xc, Zc)``; gt: ``(B, N, K, Xc, Zc)`` soft coverage; valid: ``(B, N, Xc, Zc)``.
        kind: ``ce``: cross-entropy against the soft targets, per camera the mean over valid cells,
            summed over cameras (SPEC section 5). ``bce``: the released code's form, the BEV loss
            applied to the camera planes: BCE-with-logits with ``pos_weight`` on every channel, one
            mean over every valid cell, channel and camera.
    """
    gt = gt.to(logits.dtype)
    if kind == "bce":
        weight = logits.new_full((logits.shape[2], 1, 1), float(pos_weight))
        per = F.binary_cross_entropy_with_logits(logits, gt, pos_weight=weight, reduction="none")
        if valid is None:
            return per.mean()
        mask = valid.unsqueeze(2).to(per.dtype)
        return (per * mask).sum() / (mask.sum() * per.shape[2]).clamp_min(1)
    if kind != "ce":
        raise ValueError(f"loss.asl_type: unknown kind '{kind}'")
    per = -(gt * F.log_softmax(logits, dim=2)).sum(dim=2)  # (B, N, Xc, Zc)
    mask = torch.ones_like(per) if valid is None else valid.to(per.dtype)
    per_camera = (per * mask).sum(dim=(0, 2, 3)) / mask.sum(dim=(0, 2, 3)).clamp_min(1)  # (N,)
    return per_camera.sum()
