"""From any BEV segmentation to map polylines, no retraining (docs/MODEL.md, "Vector maps").

For each scored class of a ``(C, Y, X)`` probability map on a :class:`~bimapper.geometry.BEVGrid`
(channel ``c`` is foreground where ``p_c > threshold``; HDMapNet's channels are independent):

* **line classes** (divider, boundary): the mask is thinned to one-pixel skeletons
  (``skimage.morphology.skeletonize``), the skeleton is cut at its junctions (pixels with three or
  more 8-neighbours; each junction pixel is kept at the end of every branch it joins, so branches
  meet), and each branch is ordered by walking it from one end (a loop without ends is closed);
  pixel centres become ego (x, y) metres, the line is simplified (Douglas-Peucker, half a cell)
  and dropped when shorter than ``min_length_m``. Direction: as walked (the skeleton has none; the
  instance and direction heads give one);
* **ped_crossing**: with ``crossings="edges"`` (the default) a line class like the others: the
  HDMapNet protocol this project trains on rasterises a crossing as its two long edges, so its
  vectors are those edges. With ``crossings="outline"`` (MapTR's representation) each connected
  region of at least ``min_area_m2`` becomes its closed outline (``cv2.findContours``, the outer
  pixel centres, simplified the same way, first point repeated).

Score of a polyline: the mean probability of its class over the pixels it came from (the skeleton
branch for a line, the region for a crossing), so a faint or broken detection ranks low. Works on
the ground-truth raster too (probability 1 on its cells) as a self-check of the protocol.
"""

from __future__ import annotations

import cv2
import numpy as np
import shapely
from scipy import ndimage
from skimage.morphology import skeletonize

from bimapper.data.classes import ClassSet
from bimapper.geometry import BEVGrid
from bimapper.metrics.vector_ap import Polyline

__all__ = ["POLYGON_CLASSES", "cells_to_metres", "simplify_polyline", "vectorize"]

POLYGON_CLASSES = ("ped_crossing",)
_EIGHT = np.ones((3, 3), int)


def cells_to_metres(grid: BEVGrid, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``(P, 2)`` ego-frame metres (x, y) of the cell centres at ``rows`` / ``cols`` of ``grid``."""
    xs, ys = grid.axis_centres()
    return np.stack([xs[cols], ys[rows]], axis=1)


def simplify_polyline(points: np.ndarray, tolerance: float, closed: bool) -> np.ndarray:
    """``points (P, 2)`` simplified by Douglas-Peucker within ``tolerance`` (shapely; a ring if ``closed``)."""
    if len(points) < 3:
        return points
    geom = shapely.LinearRing(points) if closed else shapely.LineString(points)
    out = np.asarray(shapely.simplify(geom, tolerance).coords)
    return out


def _walk(pixels: set[tuple[int, int]], start: tuple[int, int]) -> list[tuple[int, int]]:
    """The pixels of one branch in order from ``start`` (4-neighbours preferred, as the skeleton's
    diagonal steps follow its corners)."""
    order, seen, here = [start], {start}, start
    while True:
        r, c = here
        nxt = None
        for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1)):
            q = (r + dr, c + dc)
            if q in pixels and q not in seen:
                nxt = q
                break
        if nxt is None:
            return order
        order.append(nxt)
        seen.add(nxt)
        here = nxt


def _branches(skeleton: np.ndarray) -> list[tuple[list[tuple[int, int]], bool]]:
    """Ordered pixel chains of a skeleton cut at its junctions, each with whether it is a closed loop."""
    neighbours = ndimage.convolve(skeleton.astype(int), _EIGHT, mode="constant") - 1
    junction = skeleton & (neighbours >= 3)
    body = skeleton & ~junction
    labels, n = ndimage.label(body, structure=_EIGHT)
    out = []
    junction_px = {tuple(p) for p in np.argwhere(junction)}
    for k in range(1, n + 1):
        pix = {tuple(p) for p in np.argwhere(labels == k)}
        # a branch's ends: pixels with one neighbour inside it
        ends = [p for p in pix if sum((p[0] + dr, p[1] + dc) in pix for dr in (-1, 0, 1) for dc in (-1, 0, 1)) == 2]
        closed = not ends
        chain = _walk(pix, min(ends) if ends else min(pix))
        for end in (chain[0], chain[-1]):  # reattach the junction pixels it touches, so branches meet
            touch = [j for j in junction_px if max(abs(j[0] - end[0]), abs(j[1] - end[1])) == 1]
            if touch and not closed:
                if end == chain[0]:
                    chain.insert(0, touch[0])
                else:
                    chain.append(touch[0])
        out.append((chain, closed))
    return out


def vectorize(
    probs: np.ndarray,
    grid: BEVGrid,
    classes: ClassSet,
    threshold: float = 0.5,
    min_length_m: float = 2.0,
    min_area_m2: float = 2.0,
    crossings: str = "edges",
) -> list[Polyline]:
    """Polylines of every scored class of ``probs (C, Y, X)`` (see the module docstring), ego frame."""
    if crossings not in ("edges", "outline"):
        raise ValueError(f"vectorize: crossings 'edges' or 'outline', got {crossings!r}")
    if probs.ndim != 3 or probs.shape[1:] != grid.shape:
        raise ValueError(f"vectorize: expected (C, {grid.shape[0]}, {grid.shape[1]}) probabilities, got {probs.shape}")
    res = min(grid.res)
    out: list[Polyline] = []
    for c in classes.scored:
        name = classes.names[c]
        p = np.asarray(probs[c], np.float32)
        mask = p > threshold
        if not mask.any():
            continue
        if name in POLYGON_CLASSES and crossings == "outline":
            labels, n = ndimage.label(mask, structure=_EIGHT)
            for k in range(1, n + 1):
                region = labels == k
                if region.sum() * grid.res[0] * grid.res[1] < min_area_m2:
                    continue
                contours, _ = cv2.findContours(region.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
                ring = max(contours, key=len)[:, 0, :]  # (col, row)
                pts = simplify_polyline(cells_to_metres(grid, ring[:, 1], ring[:, 0]), 0.5 * res, closed=True)
                if len(pts) >= 3:
                    pts = np.concatenate([pts, pts[:1]]) if not np.allclose(pts[0], pts[-1]) else pts
                    out.append(Polyline(c, pts, float(p[region].mean())))
            continue
        skeleton = skeletonize(mask)
        for chain, closed in _branches(skeleton):
            rows = np.array([q[0] for q in chain])
            cols = np.array([q[1] for q in chain])
            pts = cells_to_metres(grid, rows, cols)
            if closed and len(pts) > 2:
                pts = np.concatenate([pts, pts[:1]])
            pts = simplify_polyline(pts, 0.5 * res, closed=False)
            if len(pts) < 2 or float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) < min_length_m:
                continue
            out.append(Polyline(c, pts, float(p[rows, cols].mean())))
    return out
