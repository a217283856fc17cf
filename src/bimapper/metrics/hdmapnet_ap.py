"""HDMapNet's own instance AP (its evaluation code is the definition; labelled ``hdmapnet`` beside the
MapTR-style AP of :mod:`bimapper.metrics.vector_ap`, which is what later papers report).

Per sample and class, the predicted and the ground-truth polylines are drawn as instance masks on
the BEV grid (OpenCV ``polylines``, the ground truth's thickness, one id per polyline); an
instance is the set of its cells, each at (column, row) x resolution metres. Then, per threshold
``t`` (0.2, 0.5, 1.0 m):

* **distance**: ``CD_t(P, G) = (mean_p min(d(p, G), t) + mean_g min(d(g, P), t)) / 2``, every
  nearest distance clamped at ``t``;
* **matching**: repeatedly the (prediction, ground truth) pair of smallest CD while it is below
  ``t`` (by more than float noise: a prediction wholly farther than ``t`` has CD exactly ``t`` after
  the clamp, and summation error must not make it a match); each is used once. Unmatched
  predictions are false positives; unmatched ground truth only counts in the recall's denominator;
* **precision-recall** in the order HDMapNet's code uses: entries sorted by *ascending* confidence
  (its ``sorted`` without ``reverse``; the paper is silent; we follow the code and say so), cumulative
  precision and recall (= TP / number of ground truth), made monotone (each precision the highest
  at its recall or beyond, after sorting by recall);
* **AP**: the mean over the recalls 0.1, 0.2, ..., 1.0 of the precision at the first point whose
  recall reaches it (0 when none does), in float32 as the code computes it.

A (sample, class) with neither predictions nor ground truth is skipped; the class's AP at ``t`` is
the mean over the other (sample, class) pairs (so it is a per-sample average, not a split-wide
curve). Reported per class and threshold, per class averaged over thresholds, and mAP over classes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.spatial import cKDTree

from bimapper.geometry import BEVGrid
from bimapper.metrics.vector_ap import Polyline, ap_summary

__all__ = ["HDMAPNET_THRESHOLDS", "HDMapNetAPAccumulator", "hdmapnet_sample_ap", "instance_cells"]

HDMAPNET_THRESHOLDS = (0.2, 0.5, 1.0)
SAMPLED_RECALLS = np.linspace(0.1, 1.0, 10, dtype=np.float32)
TIE = 1e-9  # a prediction wholly beyond t scores exactly t after the clamp: float noise must not match it


def instance_cells(polylines: list[Polyline], grid: BEVGrid, thickness: int) -> list[np.ndarray]:
    """Each polyline's cells ``(P, 2)`` in metres (column, row times the resolution), drawn one id per
    polyline on one canvas (a later polyline takes a shared cell, as one instance mask does)."""
    canvas = np.zeros(grid.shape, np.int32)
    for i, p in enumerate(polylines, 1):
        pix, _ = grid.metres_to_index_np(np.asarray(p.points, np.float64))
        cv2.polylines(canvas, [pix.astype(np.int32)], False, i, thickness=thickness)
    res = np.array(grid.res)
    out = []
    for i in range(1, len(polylines) + 1):
        rows, cols = np.nonzero(canvas == i)
        out.append(np.stack([cols, rows], axis=1).astype(np.float64) * res)
    return out


def hdmapnet_sample_ap(
    pred: list[np.ndarray], scores: np.ndarray, gt: list[np.ndarray], thresholds=HDMAPNET_THRESHOLDS
) -> np.ndarray:
    """AP ``(len(thresholds),)`` of one sample and class (module docstring) from instance cell sets."""
    keep = [i for i, p in enumerate(pred) if len(p)]
    pred, scores = [pred[i] for i in keep], np.asarray(scores, np.float64)[keep]
    gt = [g for g in gt if len(g)]
    trees = [cKDTree(g) for g in gt]
    # nearest distances of every pair, both ways, once; each threshold clamps them
    near = [[(trees[j].query(p)[0], cKDTree(p).query(g)[0]) for j, g in enumerate(gt)] for p in pred]
    out = np.zeros(len(thresholds), np.float32)
    for k, t in enumerate(thresholds):
        cd = np.array(
            [[0.5 * (np.minimum(a, t).mean() + np.minimum(b, t).mean()) for a, b in row] for row in near],
            np.float64,
        ).reshape(len(pred), len(gt))
        entries = []  # (confidence, is_tp) for every prediction
        taken_p = np.zeros(len(pred), bool)
        while cd.size and cd.min() < t - TIE:
            i, j = np.unravel_index(np.argmin(cd), cd.shape)
            entries.append((scores[i], True))
            taken_p[i] = True
            cd[i, :] = t
            cd[:, j] = t
        entries += [(scores[i], False) for i in range(len(pred)) if not taken_p[i]]
        if not entries or not gt:
            continue
        entries.sort(key=lambda e: e[0])  # ascending, as HDMapNet's code
        hits = np.array([e[1] for e in entries])
        tp = np.cumsum(hits).astype(np.float32)
        fp = np.cumsum(~hits).astype(np.float32)
        precision = tp / (tp + fp)
        recall = tp / np.float32(len(gt))
        order = np.argsort(recall, kind="stable")
        recall, precision = recall[order], precision[order]
        precision = np.maximum.accumulate(precision[::-1])[::-1]
        acc = np.float32(0.0)
        for r in SAMPLED_RECALLS:
            idx = np.flatnonzero(recall >= r)
            if idx.size:
                acc += precision[idx[0]]
        out[k] = acc / np.float32(len(SAMPLED_RECALLS))
    return out


@dataclass
class HDMapNetAPAccumulator:
    """HDMapNet's AP over a split: ``update(pred, gt)`` per sample (polylines), then ``compute``."""

    classes: dict[int, str]
    grid: BEVGrid
    thickness: int = 5
    thresholds: tuple[float, ...] = HDMAPNET_THRESHOLDS
    _sum: dict = field(default_factory=dict)
    _count: dict = field(default_factory=dict)

    def update(self, pred: list[Polyline], gt: list[Polyline]) -> None:
        for c in self.classes:
            p = [x for x in pred if x.cls == c and len(x.points)]
            g = [x for x in gt if x.cls == c and len(x.points)]
            if not p and not g:
                continue
            ap = hdmapnet_sample_ap(
                instance_cells(p, self.grid, self.thickness),
                np.array([x.score for x in p]),
                instance_cells(g, self.grid, self.thickness),
                self.thresholds,
            )
            self._sum[c] = self._sum.get(c, 0.0) + ap.astype(np.float64)
            self._count[c] = self._count.get(c, 0) + 1

    def compute(self) -> dict:
        """``{'ap': {class: {threshold: AP}}, 'ap_class': {...}, 'map': ..., 'thresholds': [...],
        'definition': 'hdmapnet'}``; a class never present has ``None``."""
        ap = {}
        for c, name in self.classes.items():
            n = self._count.get(c, 0)
            values = self._sum[c] / n if n else [None] * len(self.thresholds)
            ap[name] = {f"{t:g}": None if v is None else float(v) for t, v in zip(self.thresholds, values, strict=True)}
        return {**ap_summary(ap, self.thresholds), "definition": "hdmapnet"}
