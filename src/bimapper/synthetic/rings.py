"""Polygon rings as ``cv2.fillPoly`` contours, extracted from shapely once and reused.

A ground-texture level of the realistic world fills thousands of small wear polygons (paint pieces,
tyre marks, patches); asking shapely for their rings on every texture rebuild, and splitting them
with ``np.split``, cost more than the fills. A :class:`RingSet` holds the rings' coordinates of a
fixed list of geometries, so a rebuild gathers the rows of the geometries it needs, maps them to
pixels and slices them into contours.
"""

from __future__ import annotations

import numpy as np
import shapely

__all__ = ["RingSet"]


def _ranges(starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """The concatenation of ``arange(s, e)`` for every pair (all integer arrays)."""
    lengths = ends - starts
    total = int(lengths.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    offsets = np.repeat(starts - np.cumsum(lengths) + lengths, lengths)
    return offsets + np.arange(total)


class RingSet:
    """Every ring (exterior and interiors) of the polygons among ``geoms`` (polygons and multipolygons;
    ``None``, empty and other geometries contribute none), in order: geometry, part, ring."""

    def __init__(self, geoms) -> None:
        arr = np.empty(len(geoms), dtype=object)
        arr[:] = [shapely.Polygon() if g is None else g for g in geoms]
        parts, part_of = shapely.get_parts(arr, return_index=True)
        polygons = shapely.get_type_id(parts) == 3
        rings, ring_of = shapely.get_rings(parts[polygons], return_index=True)
        counts = shapely.get_num_coordinates(rings)
        rings, ring_of, counts = rings[counts > 0], ring_of[counts > 0], counts[counts > 0]
        self.coords = shapely.get_coordinates(rings)  # (P, 2) float64, ring after ring
        self._end = np.cumsum(counts)
        self._start = self._end - counts
        owner = part_of[polygons][ring_of]  # non-decreasing: the geometry of every ring
        ids = np.arange(len(arr))
        self._first, self._last = np.searchsorted(owner, ids), np.searchsorted(owner, ids, side="right")

    def contours(self, to_pixel, which: np.ndarray | None = None) -> list[np.ndarray]:
        """The rings of geometries ``which`` (indices, in that order; ``None``: all) as ``(V, 2)`` int32
        contours with 4 fractional bits (``shift=4``); ``to_pixel`` maps ``(P, 2)`` coordinates to
        pixel coordinates (pixel centres at integers) elementwise."""
        if which is None:
            rings = np.arange(len(self._start))
        else:
            which = np.asarray(which, np.int64)
            rings = _ranges(self._first[which], self._last[which])
        if rings.size == 0:
            return []
        start, end = self._start[rings], self._end[rings]
        pix = np.round(to_pixel(self.coords[_ranges(start, end)]) * 16).astype(np.int32)
        cut = np.cumsum(end - start).tolist()
        return [pix[a:b] for a, b in zip([0, *cut[:-1]], cut, strict=True)]

    def ring_counts(self, which: np.ndarray) -> np.ndarray:
        """How many rings each geometry of ``which`` contributes to :meth:`contours`."""
        which = np.asarray(which, np.int64)
        return self._last[which] - self._first[which]
