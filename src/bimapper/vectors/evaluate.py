"""Vector AP of a model over a split (``eval`` adds it to metrics.json for every model).

The predictions are the vectoriser's polylines of the model's BEV probabilities (sigmoid of the
logits; :func:`bimapper.vectors.vectorize`); the ground truth is the sample's map vectors
(:class:`bimapper.gt.vectors.MapVectorizer`, the same HDMapNet protocol the raster comes from:
dividers, crossings as their two long edges, boundaries; or crossings as closed outlines with
``crossings="outline"``), on the grid's extent. The metric is :mod:`bimapper.metrics.vector_ap`.
"""

from __future__ import annotations

from typing import Any

import torch

from bimapper.data.classes import ClassSet
from bimapper.geometry import BEVGrid
from bimapper.metrics.vector_ap import THRESHOLDS, Polyline, VectorAPAccumulator
from bimapper.vectors.raster import vectorize

__all__ = ["VectorEvaluation", "ground_truth_polylines"]


def ground_truth_polylines(provider, sample: dict[str, Any], grid: BEVGrid, crossings: str = "edges") -> list[Polyline]:
    """The sample's ground-truth polylines on ``grid``'s extent (ego frame, metres)."""
    vectors = provider.vectors(sample)
    out = [Polyline(v.cls, v.points) for v in vectors if crossings == "edges" or v.cls != 2]
    if crossings == "outline":
        pose = torch.as_tensor(sample["ego_pose"]).double().numpy()
        rings = provider.vectorizer(sample["meta"]["map_id"]).crossing_outlines(pose, grid.extent)
        out += [Polyline(2, r) for r in rings]
    return out


class VectorEvaluation:
    """Accumulates vector AP over batches: ``update(batch, logits)`` per batch, then ``compute()``."""

    def __init__(self, provider, classes: ClassSet, grid: BEVGrid, thresholds=THRESHOLDS, crossings: str = "edges"):
        self.provider, self.classes, self.grid, self.crossings = provider, classes, grid, crossings
        self.acc = VectorAPAccumulator({c: classes.names[c] for c in classes.scored}, tuple(thresholds))

    def update(self, batch: dict[str, Any], logits: torch.Tensor) -> None:
        """``logits (B, C, Y, X)`` of the collated ``batch``; its samples' poses and map ids give the truth."""
        probs = torch.sigmoid(logits.float()).cpu().numpy()
        for b in range(probs.shape[0]):
            sample = {"ego_pose": batch["ego_pose"][b].cpu(), "meta": batch["meta"][b]}
            pred = vectorize(probs[b], self.grid, self.classes, crossings=self.crossings)
            self.acc.update(pred, ground_truth_polylines(self.provider, sample, self.grid, self.crossings))

    def compute(self) -> dict[str, Any]:
        return {**self.acc.compute(), "source": "vectoriser", "crossings": self.crossings}
