"""Rasterising map vectors on a BEV grid, HDMapNet protocol (SPEC section 3).

Each class is drawn with OpenCV ``polylines`` at ``thickness`` (default 5) on integer pixel
coordinates ``floor((coord - min) / res)``; OpenCV paints a thickness-t line t + 2 px wide with
round caps. Overlap filter: each class is drawn again at ``thickness + 4``, and a pixel of a
lower-priority class inside the wide band of a higher one is erased (priority boundary >
ped_crossing > divider), so classes are mutually exclusive. Background = no class.
"""

from __future__ import annotations

import cv2
import numpy as np

from bimapper.geometry import BEVGrid
from bimapper.gt.vectors import MapVector

__all__ = ["rasterise", "one_hot", "PRIORITY"]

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


def one_hot(index: np.ndarray, num_classes: int) -> np.ndarray:
    """Class-index map ``(...)`` -> one-hot ``(K, ...)`` uint8."""
    return (index[None] == np.arange(num_classes, dtype=index.dtype).reshape(-1, *[1] * index.ndim)).astype(np.uint8)
