"""Metrics (SPEC section 6): HDMapNet IoU and Chamfer, IoU by distance band, Cam2BEV confusion IoU."""

from __future__ import annotations

from bimapper.data.classes import ClassSet
from bimapper.geometry import BEVGrid
from bimapper.metrics.chamfer import MAX_DISTANCE_M, ChamferAccumulator, chamfer_sums
from bimapper.metrics.confusion import ConfusionAccumulator
from bimapper.metrics.iou import DEFAULT_BANDS, IoUAccumulator, bands_for

__all__ = [
    "DEFAULT_BANDS",
    "bands_for",
    "MAX_DISTANCE_M",
    "BEVMetrics",
    "ChamferAccumulator",
    "ConfusionAccumulator",
    "IoUAccumulator",
    "chamfer_sums",
]


class BEVMetrics:
    """Everything reported for BEV predictions of one split, by the class set's protocol.

    ``hdmapnet`` protocol: IoU (overall and by band) and Chamfer over ``classes.scored``; ``cam2bev``
    protocol: IoU of ``classes.scored`` from one confusion matrix.
    """

    def __init__(self, classes: ClassSet, grid: BEVGrid, chamfer: bool = True) -> None:
        self.classes, self.grid = classes, grid
        scored = list(classes.scored)
        if classes.protocol == "cam2bev":
            self.parts = {"confusion": ConfusionAccumulator(classes.num_classes, scored)}
        else:
            x_centres = grid.cell_centres()[0, :, 0]
            reach = max(abs(grid.extent[0]), abs(grid.extent[1]))
            self.parts = {"iou": IoUAccumulator(classes.num_classes, scored, x_centres, bands_for(reach))}
            if chamfer:
                self.parts["chamfer"] = ChamferAccumulator(classes.num_classes, scored, grid.res)
        self.samples = 0

    def update(self, logits, gt, valid=None) -> None:
        self.samples += int(logits.shape[0])
        for part in self.parts.values():
            part.update(logits, gt, valid)

    def compute(self) -> dict:
        out: dict = {"samples": self.samples, "classes": list(self.classes.names)}
        for part in self.parts.values():
            out.update(part.compute())
        return out
