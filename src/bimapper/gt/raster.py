"""Rasterising map vectors on a BEV grid, HDMapNet protocol (SPEC section 3).

Each class is drawn with OpenCV ``polylines`` at ``thickness`` (default 5) on integer pixel
coordinates ``floor((coord - min) / res)``; OpenCV paints a thickness-t line t + 2 px wide with
round caps. Overlap filter: each class is drawn again at ``thickness + 4``, and a pixel of a
lower-priority class inside the wide band of a higher one is erased (priority boundary >
ped_crossing > divider), so classes are mutually exclusive. Background = no class.

Direction targets (HDMapNet's direction head, :func:`direction_raster`): every segment of every
vector drawn at the same thickness with its direction bin, ``1 + round(angle / (360 / bins)) mod
bins`` of the segment's ego-frame angle ``atan2(dy, dx)`` (x forward, y left; bin 1 = +x, angles
counter-clockwise), a pixel keeping the bin of a vector of its final class (0 elsewhere).
"""

from __future__ import annotations

import cv2
import numpy as np

from bimapper.geometry import BEVGrid
from bimapper.gt.vectors import MapVector

__all__ = ["rasterise", "direction_raster", "direction_bin", "one_hot", "PRIORITY"]

PRIORITY = (3, 2, 1)  # boundary > ped_crossing > divider (class channels)


def _class_pixels(vectors: list[MapVector], grid: BEVGrid) -> dict[int, tuple[list[np.ndarray], list[int]]]:
    """Class -> (pixel polylines, instance ids), with one metres -> pixel call for all points (the grid's
    rule, :data:`bimapper.geometry.grids.INDEX_DECIMALS`)."""
    if not vectors:
        return {}
    pix, _ = grid.metres_to_index_np(np.concatenate([v.points for v in vectors]))
    parts = np.split(pix, np.cumsum([len(v.points) for v in vectors])[:-1])
    out: dict[int, tuple[list[np.ndarray], list[int]]] = {}
    for v, p in zip(vectors, parts, strict=True):
        lines, ids = out.setdefault(v.cls, ([], []))
        lines.append(p)
        ids.append(v.instance)
    return out


def _mask(shape: tuple[int, int], lines: list[np.ndarray], thickness: int) -> np.ndarray:
    canvas = np.zeros(shape, np.uint8)
    if lines:
        cv2.polylines(canvas, lines, False, 1, thickness=thickness)  # one call: same pixels as one per line
    return canvas.view(bool)


def rasterise(
    vectors: list[MapVector],
    grid: BEVGrid,
    thickness: int = 5,
    num_classes: int = 4,
    band: int | None = None,
    instances: bool = True,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Class-index map ``(Y, X)`` uint8 (0 = background) and instance ids ``(Y, X)`` int32 (0 = none,
    None unless ``instances``). ``band`` is the overlap-filter thickness (default ``thickness + 4``).
    """
    band = thickness + 4 if band is None else band
    shape = grid.shape
    by_class = _class_pixels(vectors, grid)
    index = np.zeros(shape, np.uint8)
    taken = np.zeros(shape, bool)  # union of the wide bands of higher-priority classes
    order = [c for c in PRIORITY if c < num_classes and c in by_class]
    for k, c in enumerate(order):
        lines = by_class[c][0]
        index[_mask(shape, lines, thickness) & ~taken] = c
        if k + 1 < len(order):  # the lowest class's band erases nothing
            taken |= _mask(shape, lines, band)
    if not instances:
        return index, None
    ids = np.zeros(shape, np.int32)
    for c in order:  # each pixel keeps the id of a vector of its final class
        drawn = np.zeros(shape, np.int32)
        for line, instance in zip(*by_class[c], strict=True):
            cv2.polylines(drawn, [line], False, instance, thickness=thickness)
        ids[index == c] = drawn[index == c]
    return index, ids


def direction_bin(dxy: np.ndarray, bins: int = 36) -> np.ndarray:
    """Direction bins ``1..bins`` of ego-frame steps ``(..., 2)`` (dx, dy): bin 1 points along +x."""
    angle = np.degrees(np.arctan2(dxy[..., 1], dxy[..., 0])) % 360.0
    return (np.floor(angle / (360.0 / bins) + 0.5).astype(np.int64) % bins) + 1


def direction_raster(
    vectors: list[MapVector], grid: BEVGrid, index: np.ndarray, thickness: int = 5, bins: int = 36
) -> np.ndarray:
    """Forward direction bin per pixel ``(Y, X)`` uint8 (0 = none) for the class map ``index`` of
    :func:`rasterise` (module docstring); the reverse direction is ``bin + bins / 2`` (mod bins)."""
    out = np.zeros(grid.shape, np.uint8)
    by_class = _class_pixels(vectors, grid)
    metric = {}
    for v in vectors:
        metric.setdefault(v.cls, []).append(v.points)
    for c, (lines, _) in by_class.items():
        drawn = np.zeros(grid.shape, np.uint8)
        for pix, pts in zip(lines, metric[c], strict=True):
            if len(pix) < 2:
                continue
            steps = direction_bin(np.diff(pts, axis=0), bins)
            for k in range(len(pix) - 1):
                p, q = pix[k], pix[k + 1]
                cv2.line(drawn, (int(p[0]), int(p[1])), (int(q[0]), int(q[1])), int(steps[k]), thickness=thickness)
        out[index == c] = drawn[index == c]
    return out


def one_hot(index: np.ndarray, num_classes: int) -> np.ndarray:
    """Class-index map ``(...)`` -> one-hot ``(K, ...)`` uint8."""
    return (index[None] == np.arange(num_classes, dtype=index.dtype).reshape(-1, *[1] * index.ndim)).astype(np.uint8)
