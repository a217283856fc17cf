"""What the realistic synthetic world adds to a town (``data.synthetic.realism``, docs/synthetic.md).

A :class:`World` wraps a :class:`~bimapper.synthetic.town.Town` (whose map and base objects are
unchanged, so the ground truth is the flat world's) with, per switch:

* ``terrain``: the town's :class:`~bimapper.synthetic.terrain.Terrain`;
* ``traffic``: more parked and moving vehicles (``traffic_factor`` times the base density) and
  pedestrians walking over and standing beside every crossing;
* ``surface``: :class:`Wear`: asphalt patches, wheel-path tyre marks, manhole covers and puddles
  (polygons, global frame) and the seed of the paint-fading noise;
* street lamps (the tops of the town's poles), lit at dusk and night.

Every addition draws from its own stream of ``(seed, split, index)``, so switching one on changes
nothing else, and all of them off gives back the town itself.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from bimapper.synthetic.rings import RingSet
from bimapper.synthetic.terrain import Terrain, town_terrain
from bimapper.synthetic.town import Box3D, MovingVehicle, Town, TownConfig, _vehicles, moving_at, seed_for

__all__ = ["World", "Wear", "make_world"]

_CLOTHES = ((40, 40, 60), (150, 40, 40), (60, 90, 150), (200, 200, 190), (90, 80, 60), (30, 110, 80))
LAMP_HEIGHT = 6.0


@dataclass(frozen=True)
class Wear:
    """Road-surface wear of a town as solid-colour polygon layers (global frame) in drawing order:
    patches, tyre marks, the town's paint cut into pieces each faded by its own amount (missing
    pieces left out), later patches over the paint, puddles; then manhole covers and the puddles'
    wetness. ``noise_seed`` seeds the render-time asphalt grain."""

    layers: tuple[tuple[tuple[int, int, int], tuple[Polygon, ...]], ...]  # (rgb, polygons)
    manholes: tuple[Point, ...]  # centres (0.7 m covers)
    puddles: tuple[Polygon, ...]
    noise_seed: int

    def __post_init__(self) -> None:
        polys = [p for _, ps in self.layers for p in ps]
        layer = np.repeat(np.arange(len(self.layers)), [len(ps) for _, ps in self.layers])
        object.__setattr__(self, "_all", (RingSet(polys), layer, shapely.STRtree(polys)))
        puddles = list(self.puddles)
        object.__setattr__(self, "_puddles", (RingSet(puddles), shapely.STRtree(puddles)) if puddles else None)

    def layer_contours_in(self, region, to_pixel) -> list[tuple[tuple[int, int, int], list[np.ndarray]]]:
        """Per layer, in drawing order, the fillPoly contours (``to_pixel``, shift=4; see
        :class:`~bimapper.synthetic.rings.RingSet`) of its polygons whose bounding boxes meet ``region``."""
        rings, layer, tree = self._all
        hit = np.sort(tree.query(region))
        if hit.size == 0:
            return []
        contours = rings.contours(to_pixel, hit)
        # the hit polygons' rings, in order: cut where the layer changes (ends[i]: rings up to hit i)
        ends = np.cumsum(rings.ring_counts(hit)).tolist()
        firsts = [0, *(np.flatnonzero(np.diff(layer[hit])) + 1).tolist()]
        out = []
        for a, b in zip(firsts, [*firsts[1:], hit.size], strict=True):
            lo, hi = ends[a - 1] if a else 0, ends[b - 1]
            if hi > lo:
                out.append((self.layers[layer[hit[a]]][0], contours[lo:hi]))
        return out

    def puddle_contours_in(self, region, to_pixel) -> list[np.ndarray]:
        """The fillPoly contours of the puddles that intersect ``region``."""
        if self._puddles is None:
            return []
        rings, tree = self._puddles
        return rings.contours(to_pixel, np.sort(tree.query(region, predicate="intersects")))


@dataclass(frozen=True)
class World:
    """A town and its realism layers (``None`` / empty where the switch is off)."""

    town: Town
    terrain: Terrain | None = None
    wear: Wear | None = None
    extra_boxes: tuple[Box3D, ...] = ()
    extra_moving: tuple[MovingVehicle, ...] = ()
    lamps: np.ndarray | None = None  # (L, 3) street-lamp positions
    shadows: bool = False

    @property
    def realistic(self) -> bool:
        return bool(self.terrain is not None or self.wear is not None or self.extra_moving or self.shadows)

    def boxes_at(self, t: float) -> list[Box3D]:
        """Every box at time ``t``: the town's, then the additions; standing on the terrain if any.
        Static boxes are lifted once (:attr:`_static`); only the moving ones per frame."""
        moving, extra_moving = moving_at(self.town.moving, t), moving_at(self.extra_moving, t)
        if self.terrain is None:
            return self.town.boxes + moving + list(self.extra_boxes) + extra_moving
        town_static, extra_static = self._static
        return town_static + self._lift(moving) + extra_static + self._lift(extra_moving)

    @functools.cached_property
    def _static(self) -> tuple[list[Box3D], list[Box3D]]:
        return self._lift(list(self.town.boxes)), self._lift(list(self.extra_boxes))

    def _lift(self, boxes: list[Box3D]) -> list[Box3D]:
        if not boxes:
            return []
        base = self.terrain.height(np.array([b.x for b in boxes]), np.array([b.y for b in boxes]))
        out = []
        for b, z in zip(boxes, base, strict=True):
            if b.kind == "building":  # foundations: the lowest corner, so no building floats on a slope
                fp = np.asarray(b.footprint().exterior.coords)[:4]
                z = float(self.terrain.height(fp[:, 0], fp[:, 1]).min())
            out.append(replace(b, z0=b.z0 + float(z)))
        return out


def _rect(x: float, y: float, yaw: float, length: float, width: float) -> Polygon:
    return Box3D("patch", x, y, yaw, length, width, 0.0).footprint()


_ROAD_RGB = np.array([72, 72, 76], np.float64)
_PAINT_RGB = {"white": (235, 235, 230), "yellow": (225, 185, 40)}
_FADE_LEVELS = 6


def _pieces(polys, size: float) -> list[Polygon]:
    """``polys`` cut by a grid of ``size`` m cells (world aligned), empty and sliver pieces dropped."""
    out = []
    for p in polys:
        x0, y0, x1, y1 = p.bounds
        if max(x1 - x0, y1 - y0) <= size:
            out.append(p)
            continue
        xs = np.arange(math.floor(x0 / size) * size, x1, size)
        ys = np.arange(math.floor(y0 / size) * size, y1, size)
        gx, gy = np.meshgrid(xs, ys)
        cells = shapely.box(gx.ravel(), gy.ravel(), gx.ravel() + size, gy.ravel() + size)
        parts = shapely.intersection(p, cells)
        out += [g for g in parts if not g.is_empty and g.area > 0.002]
    return out


def lattice_values(i: np.ndarray, j: np.ndarray, seed: int) -> np.ndarray:
    """Pseudo-random values in [0, 1) at integer lattice points ``(i, j)`` (a hash of the index and
    ``seed``: the same on every machine, at any level)."""
    h = (i.astype(np.int64) * 73856093) ^ (j.astype(np.int64) * 19349663) ^ (seed & 0x7FFFFFFF)
    h = (h ^ (h >> 13)) * 0x5BD1E995 & 0xFFFFFFFF
    h = (h ^ (h >> 15)) * 0x27D4EB2D & 0xFFFFFFFF
    return (((h ^ (h >> 16)) & 0xFFFFFF) / float(1 << 24)).astype(np.float32)


def value_noise_at(x: np.ndarray, y: np.ndarray, cell: float, seed: int) -> np.ndarray:
    """Smooth noise in [0, 1) at world points: hashed lattice values every ``cell`` m, smoothstep-interpolated."""
    u, v = np.asarray(x, np.float64) / cell, np.asarray(y, np.float64) / cell
    i0, j0 = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
    fu, fv = u - i0, v - j0
    fu, fv = fu * fu * (3 - 2 * fu), fv * fv * (3 - 2 * fv)
    top = lattice_values(i0, j0, seed) * (1 - fu) + lattice_values(i0 + 1, j0, seed) * fu
    bottom = lattice_values(i0, j0 + 1, seed) * (1 - fu) + lattice_values(i0 + 1, j0 + 1, seed) * fu
    return top * (1 - fv) + bottom * fv


def _grouped(polys: list[Polygon], rgbs: list[tuple[int, int, int]]) -> list[tuple[tuple[int, int, int], tuple]]:
    groups: dict[tuple[int, int, int], list[Polygon]] = {}
    for p, c in zip(polys, rgbs, strict=True):
        groups.setdefault(c, []).append(p)
    return [(c, tuple(ps)) for c, ps in sorted(groups.items())]


def _faded(rgb, fade: float) -> tuple[int, int, int]:
    return tuple(int(round(v)) for v in _ROAD_RGB + (np.array(rgb) - _ROAD_RGB) * fade)  # type: ignore[return-value]


def _wear(town: Town, rng: np.random.Generator) -> Wear:
    road = town.road_area
    seed = int(rng.integers(1 << 30))
    patches, tracks, manholes, puddles = [], [], [], []
    for r in town.roads:
        length = r.centre.length
        for _ in range(rng.poisson(length / 40.0)):  # patched asphalt: a repair every 40 m on average
            p = r.centre.interpolate(rng.uniform(0, length))
            q = r.centre.interpolate(min(length, r.centre.project(p) + 1.0))
            yaw = math.atan2(q.y - p.y, q.x - p.x) + rng.normal(0, 0.05)
            off = rng.uniform(-r.half_width, r.half_width)
            poly = _rect(
                p.x - off * math.sin(yaw), p.y + off * math.cos(yaw), yaw, rng.uniform(1.5, 9), rng.uniform(1, 4)
            )
            grey = int(rng.choice([-14, -8, 8, 14]))
            patches.append((poly.intersection(road), tuple(int(v) for v in _ROAD_RGB + grey)))
        for forward in (True, False):  # wheel paths of every lane: 0.85 m each side of its centre
            for lane in range(r.lanes):
                centre = r.lane_centre(lane, forward)
                if centre.length > 1:
                    tracks += [centre.offset_curve(side).buffer(0.22, cap_style="flat") for side in (-0.85, 0.85)]
        for _ in range(rng.poisson(length / 45.0)):
            s = rng.uniform(0, length)
            q = r.centre.offset_curve(rng.uniform(-0.8, 0.8) * r.half_width).interpolate(s)
            manholes.append(Point(q.x, q.y))
        for _ in range(rng.poisson(length / 60.0)):  # puddles: blobs of a few discs near the road edge
            s = rng.uniform(0, length)
            side = rng.choice([-1, 1]) * rng.uniform(0.6, 0.95) * r.half_width
            c = r.centre.offset_curve(side).interpolate(s)
            blob = unary_union(
                [
                    Point(c.x + rng.normal(0, 0.6), c.y + rng.normal(0, 0.6)).buffer(rng.uniform(0.3, 1.0))
                    for _ in range(4)
                ]
            )
            puddles.append(blob.intersection(road))
    patches = [(p, c) for p, c in patches if not p.is_empty]
    cut = 2 * len(patches) // 3
    layers = _grouped([p for p, _ in patches[:cut]], [c for _, c in patches[:cut]])
    track_pieces = _pieces(tracks, 4.0)
    dark = 1 - 0.05 * rng.integers(0, 4, len(track_pieces))  # 0-15 % darker in 4 m pieces
    layers += _grouped(track_pieces, [tuple(int(round(v)) for v in _ROAD_RGB * k) for k in dark])
    for name, polys in (("yellow", town.paint.yellow), ("white", town.paint.white)):
        pieces = _pieces(polys, 2.5)
        if not pieces:
            continue
        centres = np.array([p.centroid.coords[0] for p in pieces])
        fade = np.clip(0.25 + 1.1 * value_noise_at(centres[:, 0], centres[:, 1], 6.0, seed + 3), 0, 1)
        present = value_noise_at(centres[:, 0], centres[:, 1], 1.5, seed + 4) > 0.2
        levels = np.round(fade * _FADE_LEVELS) / _FADE_LEVELS
        keep = np.flatnonzero(present & (levels > 0))
        layers += _grouped([pieces[i] for i in keep], [_faded(_PAINT_RGB[name], levels[i]) for i in keep])
    layers += _grouped([p for p, _ in patches[cut:]], [c for _, c in patches[cut:]])
    puddles = [p for p in puddles if not p.is_empty]
    layers += [((50, 50, 53), tuple(puddles))] if puddles else []
    return Wear(tuple(layers), tuple(manholes), tuple(puddles), seed)


def _pedestrians(town: Town, rng: np.random.Generator) -> tuple[list[MovingVehicle], list[Box3D]]:
    """Walkers over every crossing (back and forth along its long axis, 1.0-1.6 m/s) and people waiting
    at its ends on the sidewalk."""
    walkers, standing = [], []
    for crossing in town.map.geometries("ped_crossing"):
        rect = crossing.minimum_rotated_rectangle
        pts = np.asarray(rect.exterior.coords)[:4]
        e0, e1 = pts[1] - pts[0], pts[2] - pts[1]
        axis, across = (e0, e1) if np.linalg.norm(e0) >= np.linalg.norm(e1) else (e1, e0)
        centre = pts.mean(axis=0)
        unit = axis / max(np.linalg.norm(axis), 1e-6)
        half = np.linalg.norm(axis) / 2 + 1.5  # onto the sidewalk at each end
        for _ in range(rng.poisson(1.2)):
            lateral = rng.uniform(-0.35, 0.35) * np.linalg.norm(across) * unit[::-1] * np.array([-1, 1])
            a, b = centre - half * unit + lateral, centre + half * unit + lateral
            path = LineString([a, b, a])  # there and back: the wrap-around is continuous
            person = Box3D("pedestrian", 0, 0, 0, 0.45, 0.55, rng.uniform(1.55, 1.9), colour=_clothes(rng))
            walkers.append(MovingVehicle(path, rng.uniform(0, path.length), rng.uniform(1.0, 1.6), person))
        for _ in range(rng.poisson(1.0)):
            end = centre + rng.choice([-1, 1]) * (half + rng.uniform(0, 1.0)) * unit + rng.normal(0, 0.8, 2)
            standing.append(
                Box3D(
                    "pedestrian",
                    float(end[0]),
                    float(end[1]),
                    rng.uniform(0, 2 * math.pi),
                    0.45,
                    0.55,
                    rng.uniform(1.55, 1.9),
                    colour=_clothes(rng),
                )
            )
    return walkers, standing


def _clothes(rng: np.random.Generator) -> tuple[int, int, int]:
    return _CLOTHES[int(rng.integers(len(_CLOTHES)))]


def _traffic(town: Town, rng: np.random.Generator, factor: float) -> tuple[list[Box3D], list[MovingVehicle]]:
    base = TownConfig()
    extra = TownConfig(
        parked_per_100m=base.parked_per_100m * (factor - 1), moving_per_100m=base.moving_per_100m * (factor - 1)
    )
    parked, moving = _vehicles(rng, town.roads, extra)
    taken = [b.footprint() for b in town.boxes if b.kind in ("vehicle", "truck")]
    kept = []
    for b in parked:  # no parked car inside another
        fp = b.footprint()
        if not any(fp.intersects(o) for o in taken):
            taken.append(fp)
            kept.append(b)
    walkers, standing = _pedestrians(town, rng)
    return kept + standing, moving + walkers


def _lamps(town: Town) -> np.ndarray:
    poles = [(b.x, b.y, b.z0 + b.height) for b in town.boxes if b.kind == "pole"]
    return np.array(poles, np.float64).reshape(-1, 3)


def make_world(town: Town, seed: int, split: str, index: int, settings: tuple) -> World:
    """The realistic layers of ``town`` (town ``index`` of ``split`` for world ``seed``) for the
    ``settings`` of :meth:`RealismConfig.settings` as a sorted tuple of items (hashable)."""
    s = dict(settings)
    if not any(s.get(k) for k in ("terrain", "shadows", "surface", "weather", "traffic", "dynamics")):
        return World(town)
    terrain = wear = None
    boxes: list[Box3D] = []
    moving: list[MovingVehicle] = []
    if s["terrain"]:
        terrain = town_terrain(
            town, np.random.default_rng(seed_for("terrain", seed, split, index)), s["max_grade"], s["crossfall"]
        )
    if s["surface"]:
        wear = _wear(town, np.random.default_rng(seed_for("wear", seed, split, index)))
    if s["traffic"]:
        boxes, moving = _traffic(
            town, np.random.default_rng(seed_for("traffic", seed, split, index)), s["traffic_factor"]
        )
    lamps = None
    if s["weather"]:
        lamps = _lamps(town)
        if terrain is not None and len(lamps):
            lamps[:, 2] += terrain.height(lamps[:, 0], lamps[:, 1])
    return World(town, terrain, wear, tuple(boxes), tuple(moving), lamps, s["shadows"])
