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

__all__ = ["rasterise", "one_hot", "PRIORITY", "pixel_coords"]

PRIORITY = (3, 2, 1)  # boundary > ped_crossing > divider (class channels)


def pixel_coords(points: np.ndarray, grid: BEVGrid) -> np.ndarray:
    """Ego metres ``(P, 2)`` -> integer (col, row) ``floor((v - min) / res)`` as int32 ``(P, 2)``.

    The quotient is rounded to 1e-6 px first, so coordinates that differ only by floating-point noise
    (1e-14 m, e.g. the same curb from two different polygon unions) always land in the same pixel.
    """
    origin = np.array([grid.xbound[0], grid.ybound[0]])
    return np.floor(np.round((points - origin) / np.array(grid.res), 6)).astype(np.int32)


def _draw(
    shape: tuple[int, int],
    vectors: list[MapVector],
    cls: int,
    thickness: int,
    grid: BEVGrid,
    value: int | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    canvas = np.zeros(shape, np.uint8) if out is None else out
    for v in vectors:
        if v.cls == cls:
            cv2.polylines(
                canvas,
                [pixel_coords(v.points, grid)],
                False,
                v.instance if value is None else value,
                thickness=thickness,
            )
    return canvas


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
    masks = {c: _draw(shape, vectors, c, thickness, grid, 1).astype(bool) for c in range(1, num_classes)}
    index = np.zeros(shape, np.uint8)
    taken = np.zeros(shape, bool)  # union of the wide bands of higher-priority classes
    for c in PRIORITY:
        if c not in masks:
            continue
        index[masks[c] & ~taken] = c
        taken |= _draw(shape, vectors, c, band, grid, 1).astype(bool)
    if not instances:
        return index, None
    ids = np.zeros(shape, np.int32)
    for c in PRIORITY:  # each pixel keeps the id of a vector of its final class
        drawn = _draw(shape, vectors, c, thickness, grid, out=np.zeros(shape, np.int32))
        ids[index == c] = drawn[index == c]
    return index, ids


def one_hot(index: np.ndarray, num_classes: int) -> np.ndarray:
    """Class-index map ``(...)`` -> one-hot ``(K, ...)`` uint8."""
    return (index[None] == np.arange(num_classes, dtype=index.dtype).reshape(-1, *[1] * index.ndim)).astype(np.uint8)
