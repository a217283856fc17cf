"""Cam2BEV protocol IoU: one confusion matrix over the split at the network resolution,
``IoU_c = TP / (TP + FP + FN)``, mean over the classes (road, vehicle, static)."""

from __future__ import annotations

import torch

__all__ = ["ConfusionAccumulator"]


class ConfusionAccumulator:
    def __init__(self, num_classes: int, classes: list[int] | None = None) -> None:
        self.k = num_classes
        self.classes = list(range(num_classes)) if classes is None else list(classes)
        self.matrix = torch.zeros(num_classes, num_classes, dtype=torch.int64)

    def update(self, logits: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor | None = None) -> None:
        pred = logits.argmax(dim=1)
        truth = gt.argmax(dim=1)
        keep = torch.ones_like(pred, dtype=torch.bool) if valid is None else valid.bool()
        idx = truth[keep] * self.k + pred[keep]
        self.matrix += torch.bincount(idx.cpu(), minlength=self.k * self.k).reshape(self.k, self.k)

    def compute(self) -> dict[str, float | list[float]]:
        m = self.matrix.double()
        tp = m.diag()
        iou = tp / (m.sum(0) + m.sum(1) - tp).clamp_min(1e-12)
        return {"iou": iou.tolist(), "miou": float(iou[self.classes].mean())}
