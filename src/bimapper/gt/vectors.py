"""Map vectors of a sample, HDMapNet protocol (SPEC section 3): divider, ped_crossing, boundary.

For an ego pose and a metric extent (a BEV grid's, or any query box), in the ego frame:

* **divider**: ``road_divider`` + ``lane_divider`` lines, clipped to the extent;
* **ped_crossing**: for each crossing polygon, the two longest edges of its *unclipped* exterior
  ring, then clipped;
* **boundary**: the exterior and interior rings of the union of all ``road_segment`` and ``lane``
  polygons (computed once per map, see :class:`MapVectorizer`), oriented as HDMapNet orients them
  (exteriors clockwise, interiors counter-clockwise: the road on the right of every line), clipped
  to the extent shrunk by 0.2 m so the extent's edge never becomes a boundary;
* every line resampled at 0, 1, 2, ... m strictly below its length (the end point is dropped, a
  piece shorter than 1 m becomes one point) and dropped with fewer than 2 points.

The ego frame for ground truth is gravity-aligned and yaw-only (the pose's pitch and roll are
ignored), as HDMapNet does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.affinity import affine_transform
from shapely.geometry import LineString, Polygon, box
from shapely.geometry.base import BaseGeometry
from shapely.ops import linemerge, unary_union

from bimapper.geometry import FlatPose
from bimapper.maps import MapSource

__all__ = ["MapVector", "MapVectorizer", "ScanVectorizer", "resample_line", "GT_CLASSES", "BOUNDARY_SHRINK_M"]

GT_CLASSES = ("divider", "ped_crossing", "boundary")  # channels 1, 2, 3 of the nuscenes-map class set
BOUNDARY_SHRINK_M = 0.2
_RING_PIECE_VERTICES = 16  # union rings are indexed in pieces of this many segments


@dataclass(frozen=True)
class MapVector:
    """One map element in the ego frame: class channel (1 divider, 2 ped_crossing, 3 boundary),
    its points ``(P, 2)`` (x, y metres, resampled at 1 m) and a per-sample instance id (1, 2, ...)."""

    cls: int
    points: np.ndarray
    instance: int


def resample_line(line: LineString, step: float = 1.0) -> np.ndarray:
    """Points at 0, step, 2 step, ... strictly below the line's length (HDMapNet's rule)."""
    return resample_lines([line], step)[0]


def _affine(geoms: np.ndarray, m: list[float]) -> np.ndarray:
    """``shapely.affinity.affine_transform`` of an array of geometries in one call (same arithmetic)."""
    a = np.array([[m[0], m[1]], [m[2], m[3]]])
    off = np.array([m[4], m[5]])
    return shapely.transform(geoms, lambda xy: np.matmul(a, xy.T).T + off)


def _line_parts(geoms: np.ndarray, with_index: bool = False):
    """The non-empty LineString parts of an array of clipping results, in order (and, with
    ``with_index``, the index of the geometry each came from)."""
    parts, i1 = shapely.get_parts(geoms, return_index=True)
    parts, i2 = shapely.get_parts(parts, return_index=True)
    keep = (shapely.get_type_id(parts) == 1) & ~shapely.is_empty(parts)
    return (list(parts[keep]), i1[i2][keep]) if with_index else list(parts[keep])


def resample_lines(lines: list[LineString], step: float = 1.0) -> list[np.ndarray]:
    """:func:`resample_line` of many lines with one shapely call (a zero-length line gives no point)."""
    if not lines:
        return []
    arr = np.array(lines, dtype=object)
    length = shapely.length(arr)
    n = np.where(length > 0, np.maximum(np.ceil(length / step), 1), 0).astype(np.int64)
    offsets = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    distances = offsets * step
    keep = distances < np.repeat(length, n)
    which = np.repeat(np.arange(len(arr)), n)[keep]
    pts = shapely.get_coordinates(shapely.line_interpolate_point(arr[which], distances[keep]))
    return np.split(pts, np.cumsum(np.bincount(which, minlength=len(arr)))[:-1])


def _lines(geom: BaseGeometry) -> list[LineString]:
    """The LineString parts of a clipping result (points and empties dropped)."""
    if geom.is_empty:
        return []
    if geom.geom_type == "LineString":
        return [geom]
    if geom.geom_type in ("MultiLineString", "GeometryCollection"):
        out = []
        for g in geom.geoms:
            out += _lines(g)
        return out
    return []


def _canonical_ring(ring: LineString, ccw: bool) -> LineString:
    """A closed ring oriented counter-clockwise (``ccw``) or clockwise, starting at its
    lexicographically smallest vertex. HDMapNet's ``vector_map.py`` sets exteriors clockwise and
    interiors counter-clockwise after the union, which puts the road on the *right* of every boundary
    line; the direction decides where the 1 m resampling starts and which sub-metre tail is dropped.
    The canonical start makes a closed ring's resampled points independent of how the union that
    produced it was computed (a curb can be on an exterior ring of one union and on an interior ring
    of another)."""
    coords = np.asarray(ring.coords)[:-1]
    x, y = coords[:, 0], coords[:, 1]
    if (np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0) != ccw:
        coords = coords[::-1]
    start = np.lexsort((coords[:, 1], coords[:, 0]))[0]
    coords = np.roll(coords, -start, axis=0)
    return LineString(np.vstack([coords, coords[:1]]))


def road_rings(polygons: list[BaseGeometry]) -> list[LineString]:
    """Exterior (clockwise) and interior (counter-clockwise) rings of the union of road polygons,
    canonical: the road lies on the right of every ring (HDMapNet)."""
    union = unary_union(polygons)
    rings = []
    for poly in getattr(union, "geoms", [union]):
        if poly.geom_type != "Polygon" or poly.is_empty:
            continue
        rings.append(_canonical_ring(LineString(poly.exterior.coords), ccw=False))
        rings += [_canonical_ring(LineString(r.coords), ccw=True) for r in poly.interiors]
    return rings


def _ped_crossing_edges(crossings: list[BaseGeometry]) -> list[LineString]:
    """The two longest edges of each crossing's own exterior ring (global frame), as HDMapNet picks
    them: squared edge lengths of the record's exterior, ``argsort`` ascending, the last two (second
    longest first). The record is used as the map stores it (an invalid one too); a MultiPolygon
    record gives two edges per part."""
    edges = []
    for part in shapely.get_parts(np.array(crossings, dtype=object)):
        xy = shapely.get_coordinates(shapely.get_exterior_ring(part))
        sq = np.square(xy[1:] - xy[:-1]).sum(1)
        for i in np.argsort(sq, kind="stable")[-2:]:
            edges.append(LineString(xy[i : i + 2]))
    return edges


def boundary_lines(
    near: dict[int, list[LineString]], rings: list[LineString], counts: list[int], to_ego: list[float], inner: Polygon
) -> list[LineString]:
    """Boundary lines in the ego frame from the pieces of each ring near the patch.

    ``counts[r]`` is the number of pieces of ring r. A ring entirely inside ``inner`` is kept whole
    (canonical start); otherwise its clipped pieces are merged along the ring's direction, so every
    line starts where the ring enters the extent.
    """
    out = []
    clip_rings = []
    for r, pieces in near.items():
        if len(pieces) == counts[r]:  # every piece near: the ring may lie entirely inside
            ring = affine_transform(rings[r], to_ego)
            if ring.within(inner):
                out.append((r, ring))
                continue
        clip_rings.append(r)
    if clip_rings:  # clip every piece of the other rings in one call, then merge each ring's pieces
        pieces = np.array([p for r in clip_rings for p in near[r]], dtype=object)
        owner = np.repeat(clip_rings, [len(near[r]) for r in clip_rings])
        parts, index = _line_parts(shapely.intersection(_affine(pieces, to_ego), inner), with_index=True)
        by_ring: dict[int, list[LineString]] = {}
        for part, i in zip(parts, index, strict=True):
            by_ring.setdefault(int(owner[i]), []).append(part)
        for r, ring_parts in by_ring.items():
            if len(ring_parts) == 1:  # nothing to merge
                out.append((r, ring_parts[0]))
            else:
                out += [(r, line) for line in _lines(linemerge(ring_parts, directed=True))]
    order = {r: i for i, r in enumerate(near)}  # rings in the order they were found
    return [line for _, line in sorted(out, key=lambda item: order[item[0]])]


class MapVectorizer:
    """Extracts the vectors of any extent around any pose from one map source.

    The union of ``road_segment`` and ``lane`` polygons and its rings are computed once, here; the
    rings are cut into pieces in an STRtree so a sample clips only what is near it, and the clipped
    pieces are merged back into continuous lines.
    """

    def __init__(self, source: MapSource) -> None:
        self.source = source
        self.rings = road_rings(source.geometries("road_segment") + source.geometries("lane"))
        # rings cut at their own vertices (no new vertices, so clipping gives the same points as
        # clipping whole rings), indexed by an STRtree
        self._pieces: list[LineString] = []
        self._piece_ring: list[int] = []
        for r, ring in enumerate(self.rings):
            coords = np.asarray(ring.coords)
            for i in range(0, len(coords) - 1, _RING_PIECE_VERTICES):
                self._pieces.append(LineString(coords[i : i + _RING_PIECE_VERTICES + 1]))
                self._piece_ring.append(r)
        self._piece_tree = shapely.STRtree(self._pieces) if self._pieces else None
        self._ring_pieces = np.bincount(np.array(self._piece_ring, int), minlength=len(self.rings)).tolist()

    def near_rings(self, patch: Polygon) -> dict[int, list[LineString]]:
        """Ring id -> its pieces that intersect ``patch`` (global frame)."""
        out: dict[int, list[LineString]] = {}
        if self._piece_tree is not None:
            for i in np.sort(self._piece_tree.query(patch, predicate="intersects")):
                out.setdefault(self._piece_ring[i], []).append(self._pieces[i])
        return out

    def _records(self, layer: str, patch: Polygon) -> list[BaseGeometry]:
        return self.source.query(layer, patch)

    def _boundary_input(self, patch: Polygon) -> tuple[dict[int, list[LineString]], list[LineString], list[int]]:
        return self.near_rings(patch), self.rings, self._ring_pieces

    def patch(self, global_T_ego: np.ndarray, extent: tuple[float, float, float, float]) -> Polygon:
        """The extent ``(xmin, xmax, ymin, ymax)`` of the yaw-only ego frame as a global polygon."""
        xmin, xmax, ymin, ymax = extent
        return affine_transform(box(xmin, ymin, xmax, ymax), FlatPose.of(global_T_ego).to_global_affine())

    def vectors(
        self, global_T_ego: np.ndarray, extent: tuple[float, float, float, float], step: float = 1.0
    ) -> list[MapVector]:
        """All vectors of the extent ``(xmin, xmax, ymin, ymax)`` (ego metres) around the pose."""
        to_ego = FlatPose.of(global_T_ego).to_ego_affine()  # global -> ego (yaw only): R(-yaw) (p - t)
        xmin, xmax, ymin, ymax = extent
        region = box(xmin, ymin, xmax, ymax)
        inner = box(
            xmin + BOUNDARY_SHRINK_M, ymin + BOUNDARY_SHRINK_M, xmax - BOUNDARY_SHRINK_M, ymax - BOUNDARY_SHRINK_M
        )
        patch = self.patch(global_T_ego, extent)
        lines: list[tuple[int, LineString]] = []
        dividers = self._records("road_divider", patch) + self._records("lane_divider", patch)
        if dividers:
            ego = _affine(np.array(dividers, dtype=object), to_ego)
            lines += [(1, part) for part in _line_parts(shapely.intersection(ego, region))]
        crossings = self._records("ped_crossing", patch)
        if crossings:
            edges = _ped_crossing_edges(crossings)
            ego = _affine(np.array(edges, dtype=object), to_ego)
            lines += [(2, part) for part in _line_parts(shapely.intersection(ego, region))]
        for part in boundary_lines(*self._boundary_input(patch), to_ego, inner):
            lines.append((3, part))
        out = []
        for (cls, _), pts in zip(lines, resample_lines([line for _, line in lines], step), strict=True):
            if len(pts) >= 2:
                out.append(MapVector(cls, pts, len(out) + 1))
        return out

    def crossing_outlines(
        self, global_T_ego: np.ndarray, extent: tuple[float, float, float, float]
    ) -> list[np.ndarray]:
        """Each pedestrian crossing as its closed outline, MapTR's representation: the crossing
        polygons of the extent (ego frame, yaw only), merged where they overlap, clipped to the
        extent, each exterior ring ``(P, 2)`` with its first point repeated last."""
        crossings = self._records("ped_crossing", self.patch(global_T_ego, extent))
        if not crossings:
            return []
        xmin, xmax, ymin, ymax = extent
        ego = _affine(np.array(crossings, dtype=object), FlatPose.of(global_T_ego).to_ego_affine())
        merged = shapely.intersection(unary_union(list(ego)), box(xmin, ymin, xmax, ymax))
        parts = shapely.get_parts(merged)
        polys = parts[shapely.get_type_id(parts) == 3]
        return [np.asarray(p.exterior.coords) for p in polys if not p.is_empty and p.area > 0]


class ScanVectorizer(MapVectorizer):
    """The straightforward reference, working the way the devkit's map explorer does: for each
    sample it intersects every record of every layer it needs with the patch (no spatial index),
    and builds the road union from the polygons that reach the patch. Same outputs as
    :class:`MapVectorizer` (the unclipped records are kept where the intersection is not empty);
    used to check it and to benchmark it."""

    def __init__(self, source: MapSource) -> None:
        self.source = source

    def _records(self, layer: str, patch: Polygon) -> list[BaseGeometry]:
        return [g for g in self.source.geometries(layer) if not g.intersection(patch).is_empty]

    def _boundary_input(self, patch: Polygon) -> tuple[dict[int, list[LineString]], list[LineString], list[int]]:
        polygons = self._records("road_segment", patch) + self._records("lane", patch)
        rings = [r for r in road_rings(polygons) if r.intersects(patch)] if polygons else []
        return {i: [r] for i, r in enumerate(rings)}, rings, [1] * len(rings)
