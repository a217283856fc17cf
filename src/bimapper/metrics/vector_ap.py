"""Vector AP: how good a predicted map is as a set of polylines (the protocol MapTR and its successors
report on nuScenes; docs/MODEL.md, "Vector maps").

Per sample and class, every polyline (ego frame, metres) is clipped to the grid's range by its
caller and resampled to ``POINTS`` (100) points evenly spaced along its length. Two polylines are
compared by the Chamfer distance of their point sets,

    CD(P, G) = ( mean_p min_g |p - g| + mean_g min_p |g - p| ) / 2,

which ignores point order, so a polyline and its reverse are the same. At a threshold ``t``,
predictions of a class are taken by descending score over the whole split; each is matched to the
ground-truth polyline of its sample with the smallest CD: a true positive when that CD <= ``t`` and
that ground truth is not yet taken, else a false positive (so a duplicate is a false positive even
when another ground truth lies within ``t``). AP is the area under the precision-recall curve with
the precision made monotone (each point the highest precision at that recall or beyond) and the
recall axis closed at 0 and 1 (the ``area`` mode of mmdetection's ``average_precision``, which
MapTR calls): ``sum (r_i - r_{i-1}) p_i``. mAP is the mean over classes of the mean over thresholds.
Thresholds: 0.5, 1.0 and 1.5 m for the 60 x 30 m range; StreamMapNet's 1.0, 1.5 and 2.0 m for
100 x 50 m. A class with no ground truth in the split has no AP (``None``, left out of the mean).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

__all__ = [
    "POINTS",
    "THRESHOLDS",
    "WIDE_THRESHOLDS",
    "Polyline",
    "VectorAPAccumulator",
    "average_precision",
    "chamfer_distance",
    "match_sample",
    "resample_polyline",
    "thresholds_for",
    "ap_summary",
]

POINTS = 100
THRESHOLDS = (0.5, 1.0, 1.5)
WIDE_THRESHOLDS = (1.0, 1.5, 2.0)  # StreamMapNet, 100 x 50 m


def thresholds_for(grid) -> tuple[float, ...]:
    """The AP thresholds of a BEV grid's range: StreamMapNet's for ranges beyond 60 x 30 m
    (100 x 50 m), MapTR's otherwise."""
    x0, x1, y0, y1 = grid.extent
    return WIDE_THRESHOLDS if (x1 - x0) > 60.0 + 1e-6 or (y1 - y0) > 30.0 + 1e-6 else THRESHOLDS


@dataclass(frozen=True)
class Polyline:
    """One map element: class channel, its points ``(P, 2)`` (ego frame, metres, in order; a closed
    outline repeats its first point last) and a confidence score (1 for ground truth)."""

    cls: int
    points: np.ndarray
    score: float = 1.0


def resample_polyline(points: np.ndarray, n: int = POINTS) -> np.ndarray:
    """``n`` points evenly spaced by arc length from the first point to the last, ``(n, 2)``; a
    polyline of zero length gives ``n`` copies of its point."""
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    if arc[-1] <= 0:
        return np.repeat(pts[:1], n, axis=0)
    at = np.linspace(0.0, arc[-1], n)
    return np.stack([np.interp(at, arc, pts[:, 0]), np.interp(at, arc, pts[:, 1])], axis=1)


def chamfer_distance(a: np.ndarray, b: np.ndarray) -> float:
    """The symmetric mean Chamfer distance of two point sets ``(N, 2)``, ``(M, 2)`` (module docstring)."""
    da, _ = cKDTree(b).query(a)
    db, _ = cKDTree(a).query(b)
    return 0.5 * (float(da.mean()) + float(db.mean()))


def match_sample(pred: list[np.ndarray], scores: np.ndarray, gt: list[np.ndarray], threshold: float) -> np.ndarray:
    """True-positive flags ``(len(pred),)`` of one sample's predictions of one class at ``threshold``,
    in the order given, by the greedy rule of the module docstring applied to ``scores``."""
    tp = np.zeros(len(pred), bool)
    if not pred or not gt:
        return tp
    cd = np.array([[chamfer_distance(p, g) for g in gt] for p in pred])
    taken = np.zeros(len(gt), bool)
    for i in np.argsort(-np.asarray(scores), kind="stable"):
        j = int(np.argmin(cd[i]))
        if cd[i, j] <= threshold and not taken[j]:
            taken[j] = tp[i] = True
    return tp


def average_precision(scores: np.ndarray, tp: np.ndarray, n_gt: int) -> float:
    """Area under the monotone precision-recall curve (module docstring) of detections with
    ``scores`` and true-positive flags ``tp`` over a split with ``n_gt`` ground-truth elements."""
    if n_gt == 0:
        return math.nan
    if len(scores) == 0:
        return 0.0
    order = np.argsort(-np.asarray(scores), kind="stable")
    hits = np.asarray(tp, bool)[order]
    ctp, cfp = np.cumsum(hits), np.cumsum(~hits)
    recall = ctp / n_gt
    precision = ctp / np.maximum(ctp + cfp, 1)
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[0.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    step = np.flatnonzero(mrec[1:] != mrec[:-1])
    return float(np.sum((mrec[step + 1] - mrec[step]) * mpre[step + 1]))


@dataclass
class VectorAPAccumulator:
    """Vector AP over a split: ``update`` once per sample with its predicted and ground-truth polylines
    (already clipped to the range), then ``compute``. ``classes``: the class channels scored with
    their names, e.g. ``{1: "divider", 2: "ped_crossing", 3: "boundary"}``."""

    classes: dict[int, str]
    thresholds: tuple[float, ...] = THRESHOLDS
    points: int = POINTS
    _scores: dict = field(default_factory=dict)
    _tp: dict = field(default_factory=dict)
    _n_gt: dict = field(default_factory=dict)

    def update(self, pred: list[Polyline], gt: list[Polyline]) -> None:
        for c in self.classes:
            p = [x for x in pred if x.cls == c and len(x.points)]
            g = [resample_polyline(x.points, self.points) for x in gt if x.cls == c and len(x.points)]
            pts = [resample_polyline(x.points, self.points) for x in p]
            scores = np.array([x.score for x in p], np.float64)
            self._n_gt[c] = self._n_gt.get(c, 0) + len(g)
            for t in self.thresholds:
                self._scores.setdefault((c, t), []).append(scores)
                self._tp.setdefault((c, t), []).append(match_sample(pts, scores, g, t))

    def compute(self) -> dict:
        """``{'ap': {class: {threshold: AP}}, 'ap_class': {class: mean over thresholds}, 'map': mean
        over classes, 'thresholds': [...], 'n_gt': {class: count}}``, AP as fractions; a class with no
        ground truth in the split has ``None`` (JSON null), left out of the mean."""
        ap: dict[str, dict[str, float | None]] = {}
        for c, name in self.classes.items():
            ap[name] = {}
            for t in self.thresholds:
                scores = np.concatenate(self._scores.get((c, t), [np.zeros(0)]))
                tp = np.concatenate(self._tp.get((c, t), [np.zeros(0, bool)]))
                value = average_precision(scores, tp, self._n_gt.get(c, 0))
                ap[name][f"{t:g}"] = None if math.isnan(value) else value
        return {
            **ap_summary(ap, self.thresholds),
            "n_gt": {name: self._n_gt.get(c, 0) for c, name in self.classes.items()},
        }


def ap_summary(ap: dict[str, dict[str, float | None]], thresholds) -> dict:
    """``{'ap', 'ap_class', 'map', 'thresholds'}`` of per-class, per-threshold AP: a class's mean over
    the thresholds (None when any is None), and the mean over the classes that have one."""
    per_class = {
        n: (None if any(x is None for x in v.values()) else float(np.mean(list(v.values())))) for n, v in ap.items()
    }
    valid = [v for v in per_class.values() if v is not None]
    return {
        "ap": ap,
        "ap_class": per_class,
        "map": float(np.mean(valid)) if valid else None,
        "thresholds": list(thresholds),
    }
