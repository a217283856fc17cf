"""Chamfer distance, HDMapNet protocol, with exact Euclidean distance transforms.

Per sample and class: the predicted and GT pixels of that class as point sets (pixel centres, in
metres). ``CD_p`` = mean over predicted pixels of the distance to the nearest GT pixel, ``CD_L``
the reverse, ``CD`` the pooled mean of both. An empty side costs 5 m per pixel of the other; the
nearest-neighbour distances are summed **unclipped**, sums and counts are pooled over the split,
and only the pooled means are capped at 5 m (HDMapNet's ``semantic_mask_chamfer_dist_cum`` and its
evaluation script).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from scipy.ndimage import distance_transform_edt

__all__ = ["ChamferAccumulator", "chamfer_sums", "MAX_DISTANCE_M"]

MAX_DISTANCE_M = 5.0


def chamfer_sums(pred: np.ndarray, gt: np.ndarray, res_yx: tuple[float, float]) -> tuple[float, int, float, int]:
    """For boolean masks ``(Y, X)``: (sum of pred->GT distances, #pred, sum of GT->pred distances, #GT),
    distances in metres, unclipped; an empty side charges 5 m per pixel of the other."""
    n_p, n_g = int(pred.sum()), int(gt.sum())
    if n_g == 0:
        sum_p = MAX_DISTANCE_M * n_p
    else:
        sum_p = float(distance_transform_edt(~gt, sampling=res_yx)[pred].sum())
    if n_p == 0:
        sum_l = MAX_DISTANCE_M * n_g
    else:
        sum_l = float(distance_transform_edt(~pred, sampling=res_yx)[gt].sum())
    return sum_p, n_p, sum_l, n_g


class ChamferAccumulator:
    """Split-level Chamfer per foreground class. ``update(logits, gt, valid)`` as :class:`IoUAccumulator`."""

    def __init__(self, num_classes: int, foreground: Sequence[int], res_xy: tuple[float, float]) -> None:
        self.k, self.foreground = num_classes, list(foreground)
        self.res_yx = (res_xy[1], res_xy[0])
        self.sums = np.zeros((num_classes, 4))  # sum_p, n_p, sum_l, n_l

    def update(self, logits: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor | None = None) -> None:
        pred = logits.argmax(dim=1).cpu().numpy()
        truth = gt.bool().cpu().numpy()
        keep = np.ones(pred.shape, bool) if valid is None else valid.bool().cpu().numpy()
        for b in range(pred.shape[0]):
            for c in self.foreground:
                self.sums[c] += chamfer_sums((pred[b] == c) & keep[b], truth[b, c] & keep[b], self.res_yx)

    def compute(self) -> dict[str, list[float]]:
        s = self.sums
        with np.errstate(invalid="ignore", divide="ignore"):
            cd_p = np.where(s[:, 1] > 0, s[:, 0] / s[:, 1], 0.0)
            cd_l = np.where(s[:, 3] > 0, s[:, 2] / s[:, 3], 0.0)
            cd = np.where(s[:, 1] + s[:, 3] > 0, (s[:, 0] + s[:, 2]) / (s[:, 1] + s[:, 3]), 0.0)
        cd_p, cd_l, cd = (np.minimum(v, MAX_DISTANCE_M) for v in (cd_p, cd_l, cd))  # only the pooled means
        return {"cd_pred": cd_p.tolist(), "cd_gt": cd_l.tolist(), "cd": cd.tolist()}
