"""Vector AP of a model over a split (``eval`` adds it to metrics.json for every model).

The predictions are the polylines of :func:`bimapper.vectors.predicted_polylines`: from the model's
BEV probabilities (sigmoid of the logits) by the vectoriser, or with HDMapNet's instance and
direction heads when the model has them (the metrics say which under ``source``); the ground
truth is the sample's map vectors (:class:`bimapper.gt.vectors.MapVectorizer`, the same HDMapNet
protocol the raster comes from: dividers, crossings as their two long edges, boundaries; or
crossings as closed outlines with ``crossings="outline"``), on the grid's extent. The metrics are
:mod:`bimapper.metrics.vector_ap` (MapTR's) and :mod:`bimapper.metrics.hdmapnet_ap` (HDMapNet's).
"""

from __future__ import annotations

from typing import Any

import torch

from bimapper.data.classes import ClassSet
from bimapper.geometry import BEVGrid
from bimapper.metrics.hdmapnet_ap import HDMapNetAPAccumulator
from bimapper.metrics.vector_ap import THRESHOLDS, Polyline, VectorAPAccumulator
from bimapper.vectors import HEAD_KEYS, predicted_polylines, vector_source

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

    def __init__(
        self,
        provider,
        classes: ClassSet,
        grid: BEVGrid,
        thresholds=THRESHOLDS,
        crossings: str = "edges",
        head_cfg=None,
    ):
        self.provider, self.classes, self.grid, self.crossings = provider, classes, grid, crossings
        self.head_cfg = head_cfg
        self.acc = VectorAPAccumulator({c: classes.names[c] for c in classes.scored}, tuple(thresholds))
        self.hdmapnet = HDMapNetAPAccumulator({c: classes.names[c] for c in classes.scored}, grid)
        # with the heads, the vectoriser on the same logits too: the two post-processings, one checkpoint
        self.alt = VectorAPAccumulator({c: classes.names[c] for c in classes.scored}, tuple(thresholds))
        self.source = "vectoriser"

    def update(self, batch: dict[str, Any], logits: torch.Tensor, outputs: dict | None = None) -> None:
        """``logits (B, C, Y, X)`` of the collated ``batch`` (and the model's other ``outputs``, where the
        heads' are); its samples' poses and map ids give the truth."""
        probs = torch.sigmoid(logits.float()).cpu().numpy()
        heads = {k: outputs[k].float().cpu().numpy() for k in HEAD_KEYS if k in outputs} if outputs else {}
        for b in range(probs.shape[0]):
            sample = {"ego_pose": batch["ego_pose"][b].cpu(), "meta": batch["meta"][b]}
            item = {k: v[b] for k, v in heads.items()} or None
            self.source = vector_source(item)
            pred = predicted_polylines(probs[b], self.grid, self.classes, item, self.head_cfg, self.crossings)
            truth = ground_truth_polylines(self.provider, sample, self.grid, self.crossings)
            self.acc.update(pred, truth)
            self.hdmapnet.update(pred, truth)
            if self.source == "heads":
                self.alt.update(
                    predicted_polylines(probs[b], self.grid, self.classes, None, None, self.crossings), truth
                )

    def compute(self) -> dict[str, Any]:
        out = {
            **self.acc.compute(),
            "hdmapnet": self.hdmapnet.compute(),
            "source": self.source,
            "crossings": self.crossings,
        }
        if self.source == "heads":
            out["vectoriser"] = self.alt.compute()  # the same checkpoint's logits through the vectoriser
        return out
