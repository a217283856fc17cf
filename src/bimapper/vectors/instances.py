"""Polylines from HDMapNet's instance-embedding and direction heads (docs/MODEL.md, "Vector maps").

Per scored class ``c`` of a prediction (foreground where ``p_c > threshold``, as the vectoriser):

1. **instances**: the foreground cells' embeddings are clustered by DBSCAN (``cluster_eps``,
   ``cluster_min_samples``; HDMapNet's post-processing; scikit-learn); noise cells are dropped. Over
   ``MAX_CLUSTER_CELLS`` cells, DBSCAN runs on an even subsample (every k-th cell in row-major order)
   and each other cell takes the label of its nearest subsampled cell in embedding space when that
   one lies within ``cluster_eps`` and is not noise (bounded memory for a model whose embeddings
   have not separated yet);
2. **ordering** each instance into a polyline along the direction field, on the one-pixel skeleton
   of its cells (``skimage.morphology.skeletonize``; the centre line, whatever the width): from the cell
   farthest from the instance's centroid, step repeatedly to the cell ahead (within ``STEP_CELLS``
   cells, the largest advance along the heading less half the sideways offset), the heading being
   the predicted direction at the current cell (the arg-max bin of channels 1..D; of its two senses
   the one that agrees with the last step) averaged with the last step; cells within the step
   radius of the walked segments are consumed; where no free cell is ahead the walk ends on the
   farthest cell ahead within reach, used or not (so a line keeps its end). When cells remain
   behind the start the walk runs again from the start the other way and the two halves are
   joined; cells still left start further pieces of the same instance, kept when one uses at
   least ``MIN_PIECE_SHARE`` of the skeleton (a branch, not a spur at a cap or a ragged edge);
3. pixel centres become ego (x, y) metres, Douglas-Peucker at half a cell, pieces shorter than
   ``min_length_m`` dropped; score = the class's mean probability over the instance's cells.

Pure numpy / scipy / scikit-learn, so the ONNX path (onnxruntime outputs) and PyTorch give the
same polylines for the same arrays.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from skimage.morphology import skeletonize
from sklearn.cluster import DBSCAN

from bimapper.config import VectorHeadConfig
from bimapper.data.classes import ClassSet
from bimapper.geometry import BEVGrid
from bimapper.metrics.vector_ap import Polyline
from bimapper.vectors.raster import cells_to_metres, simplify_polyline

__all__ = ["MAX_CLUSTER_CELLS", "STEP_CELLS", "cluster_cells", "trace_instance", "vectorize_instances"]

MAX_CLUSTER_CELLS = 6000
STEP_CELLS = 3.0
MIN_PIECE_SHARE = 0.25  # a further piece of an instance must use this share of its skeleton cells


def cluster_cells(embedding: np.ndarray, eps: float, min_samples: int) -> np.ndarray:
    """DBSCAN labels ``(P,)`` (-1 noise) of cell embeddings ``(P, E)`` (module docstring, step 1)."""
    p = len(embedding)
    if p == 0:
        return np.zeros(0, np.int64)
    stride = int(np.ceil(p / MAX_CLUSTER_CELLS))
    sub = embedding[::stride]
    labels_sub = DBSCAN(eps=eps, min_samples=max(1, min_samples // stride)).fit(sub).labels_
    if stride == 1:
        return labels_sub
    dist, nearest = cKDTree(sub).query(embedding, k=1)
    labels = labels_sub[nearest]
    labels[dist > eps] = -1
    return labels


def _consume(xy: np.ndarray, free: np.ndarray, tree, a: np.ndarray, b: np.ndarray, radius: float) -> None:
    """Mark every cell within ``radius`` of the segment ``a``-``b`` as used."""
    ab = b - a
    length = float(np.linalg.norm(ab))
    idx = np.asarray(tree.query_ball_point((a + b) / 2, length / 2 + radius), np.int64)
    if idx.size == 0:
        return
    t = np.clip(((xy[idx] - a) @ ab) / max(length**2, 1e-12), 0.0, 1.0)
    gap = np.linalg.norm(xy[idx] - (a + t[:, None] * ab), axis=1)
    free[idx[gap <= radius]] = False


def _walk(xy: np.ndarray, angle: np.ndarray, free: np.ndarray, start: int, heading: np.ndarray, tree, radius: float):
    """Cell indices visited from ``start`` along ``heading`` (module docstring, step 2); marks ``free``."""
    path, here = [start], start
    _consume(xy, free, tree, xy[here], xy[here], radius)  # the start's disc: a segment of length 0
    while True:
        every = np.asarray(tree.query_ball_point(xy[here], 2 * radius), np.int64)
        near = every[free[every]]
        d = xy[near] - xy[here]
        ahead = d @ heading
        side = np.abs(d[:, 0] * heading[1] - d[:, 1] * heading[0])
        score = ahead - 0.5 * side
        ok = ahead > 0
        if not ok.any():  # the end: reach out to the farthest cell ahead, used or not (the line's real end)
            reach = (xy[every] - xy[here]) @ heading
            if reach.size and reach.max() > radius / STEP_CELLS:
                path.append(int(every[np.argmax(reach)]))
            return path
        nxt = int(near[ok][np.argmax(score[ok])])
        step = xy[nxt] - xy[here]
        step = step / max(np.linalg.norm(step), 1e-9)
        pred = np.array([np.cos(angle[nxt]), np.sin(angle[nxt])])
        pred = pred if pred @ step >= 0 else -pred
        heading = pred + step
        heading = heading / max(np.linalg.norm(heading), 1e-9)
        _consume(xy, free, tree, xy[here], xy[nxt], radius)
        path.append(nxt)
        here = nxt


def trace_instance(xy: np.ndarray, angle: np.ndarray, radius: float) -> list[np.ndarray]:
    """Ordered pieces (each ``(L, 2)``) of one instance's cell centres ``xy (P, 2)`` with predicted
    line angles ``angle (P,)`` (radians, either sense); ``radius`` the step radius in metres."""
    tree = cKDTree(xy)
    free = np.ones(len(xy), bool)
    pieces = []
    while free.sum() >= 2:
        before = int(free.sum())
        idx = np.flatnonzero(free)
        centre = xy[idx].mean(0)
        start = int(idx[np.argmax(np.linalg.norm(xy[idx] - centre, axis=1))])
        heading = np.array([np.cos(angle[start]), np.sin(angle[start])])
        if heading @ (centre - xy[start]) < 0:
            heading = -heading
        forward = _walk(xy, angle, free, start, heading, tree, radius)
        backward = _walk(xy, angle, free, start, -heading, tree, radius)
        order = backward[::-1] + forward[1:]
        used = before - int(free.sum())
        if len(order) < 2 or (pieces and used < MIN_PIECE_SHARE * len(xy)):
            continue  # a spur of the skeleton (a cap, a ragged edge), not a branch of the map element
        pieces.append(xy[order])
    return pieces


def vectorize_instances(
    probs: np.ndarray,
    embedding: np.ndarray,
    direction_logits: np.ndarray,
    grid: BEVGrid,
    classes: ClassSet,
    cfg: VectorHeadConfig,
    threshold: float = 0.5,
    min_length_m: float = 2.0,
) -> list[Polyline]:
    """Polylines (module docstring) of ``probs (C, Y, X)``, ``embedding (E, Y, X)`` and
    ``direction_logits (D + 1, Y, X)`` on ``grid``, ego frame."""
    ny, nx = grid.shape
    for name, a in (("probs", probs), ("embedding", embedding), ("direction_logits", direction_logits)):
        if a.ndim != 3 or a.shape[1:] != (ny, nx):
            raise ValueError(f"vectorize_instances: {name} must be (*, {ny}, {nx}), got {a.shape}")
    bins = direction_logits.shape[0] - 1
    angle_map = np.argmax(direction_logits[1:], axis=0) * (2 * np.pi / bins)  # (Y, X) radians
    radius = STEP_CELLS * min(grid.res)
    out: list[Polyline] = []
    for c in classes.scored:
        p = np.asarray(probs[c], np.float32)
        rows, cols = np.nonzero(p > threshold)
        if rows.size == 0:
            continue
        labels = cluster_cells(
            np.asarray(embedding[:, rows, cols].T, np.float32), cfg.cluster_eps, cfg.cluster_min_samples
        )
        for k in np.unique(labels[labels >= 0]):
            r, q = rows[labels == k], cols[labels == k]
            score = float(p[r, q].mean())
            mask = np.zeros((ny, nx), bool)
            mask[r, q] = True
            sr, sq = np.nonzero(skeletonize(mask))  # the walk follows the instance's centre line
            if sr.size < 2:
                continue
            for piece in trace_instance(cells_to_metres(grid, sr, sq), angle_map[sr, sq], radius):
                pts = simplify_polyline(piece, 0.5 * min(grid.res), closed=False)
                if len(pts) >= 2 and float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) >= min_length_m:
                    out.append(Polyline(c, pts, score))
    return out
