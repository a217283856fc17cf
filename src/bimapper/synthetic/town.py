"""Procedural towns: road networks with lanes, markings, crossings, sidewalks, buildings, vehicles.

A town is a pure function of ``(seed, split, index)`` and a :class:`TownConfig`. Its map is an
:class:`~bimapper.maps.InMemoryMapSource` in the nuScenes map-expansion vocabulary (global frame,
metres, x east / y north), so the ground-truth code serves it unchanged; the curbs (what the
renderer draws between road and sidewalk) are exactly the outline of the union of the
``road_segment`` and ``lane`` polygons, i.e. the boundary class. Besides the map it holds what
only the renderer needs: paint (dashes, double lines, zebra stripes) and 3-D boxes.

Roads: a jittered grid graph of intersections with some edges removed (3-way junctions) and some
edges curved (quadratic Bezier centrelines); every road is two-way with 1-3 lanes per direction of
2.8-3.8 m; solid double road dividers on the centreline, dashed lane dividers between lanes of one
direction, zebra crossings at the approaches of 3- and 4-way intersections (right-hand traffic).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon, box
from shapely.ops import substring, unary_union

from bimapper.maps import InMemoryMapSource

__all__ = ["TownConfig", "Road", "Box3D", "Paint", "Town", "generate_town", "moving_at", "town_map_id", "seed_for"]

CROSSING_DEPTH = 4.0
SIDEWALK = 3.0


def seed_for(*parts: object) -> int:
    """A stable 63-bit seed from any parts (same on every machine and process, unlike ``hash``)."""
    digest = hashlib.sha256("/".join(str(p) for p in parts).encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


def town_map_id(seed: int, split: str, index: int) -> str:
    """Map id of a generated town; :func:`generate_town` can rebuild the town from its parts."""
    return f"synth-s{seed}-{split}-t{index}"


@dataclass(frozen=True)
class TownConfig:
    """Shape of the generated towns (defaults: about 300 x 300 m, 16 intersections)."""

    grid_nodes: tuple[int, int] = (4, 4)
    block_m: tuple[float, float] = (70.0, 95.0)
    lanes_per_direction: tuple[int, int] = (1, 3)
    lane_width_m: tuple[float, float] = (2.8, 3.8)
    drop_edge_prob: float = 0.2
    curved_prob: float = 0.3
    parked_per_100m: float = 3.0
    moving_per_100m: float = 2.0


@dataclass(frozen=True)
class Road:
    """A two-way road between intersections ``a`` and ``b``; ``centre`` runs from a to b."""

    a: int
    b: int
    centre: LineString
    lanes: int  # per direction
    lane_width: float
    trim_a: float  # length of the intersection area at each end (no lane markings there)
    trim_b: float

    @property
    def half_width(self) -> float:
        return self.lanes * self.lane_width

    def lane_centre(self, lane: int, forward: bool) -> LineString:
        """Centre line of lane ``lane`` (0 = next to the divider) in the driving direction (right-hand
        traffic: forward = a -> b on the right of the centreline), between the intersections."""
        inner = substring(self.centre, self.trim_a, self.centre.length - self.trim_b)
        offset = (lane + 0.5) * self.lane_width
        line = inner.offset_curve(-offset if forward else offset)
        return line if forward else LineString(line.coords[::-1])


@dataclass(frozen=True)
class Box3D:
    """An upright box: footprint centre (x, y), yaw (rad), size (length, width, height), base z."""

    kind: str  # vehicle | truck | building | pole | tree_trunk | tree_crown
    x: float
    y: float
    yaw: float
    length: float
    width: float
    height: float
    z0: float = 0.0
    colour: tuple[int, int, int] = (128, 128, 128)

    def footprint(self) -> Polygon:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hl, hw = self.length / 2, self.width / 2
        pts = [
            (self.x + c * dx - s * dy, self.y + s * dx + c * dy)
            for dx, dy in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))
        ]
        return Polygon(pts)


@dataclass(frozen=True)
class MovingVehicle:
    """A vehicle driving along a lane centre: position at time t is ``s0 + speed * t`` (wrapping)."""

    path: LineString
    s0: float
    speed: float
    box: Box3D

    def at(self, t: float) -> Box3D:
        return moving_at([self], t)[0]


def moving_at(vehicles, t: float) -> list[Box3D]:
    """The boxes of ``vehicles`` (:class:`MovingVehicle`) at time ``t``: each at ``s0 + speed * t``
    along its path (wrapping), heading along the path over the next 0.5 m (the last 0.5 m where the
    path ends). One vectorised shapely pass for all of them."""
    if not vehicles:
        return []
    paths = np.empty(len(vehicles), dtype=object)
    paths[:] = [v.path for v in vehicles]
    length = shapely.length(paths)
    s = np.array([(v.s0 + v.speed * t) % max(float(n), 1e-6) for v, n in zip(vehicles, length, strict=True)])
    p = shapely.line_interpolate_point(paths, s)
    q = shapely.line_interpolate_point(paths, np.minimum(s + 0.5, length))
    back = shapely.distance(q, p) < 1e-6
    if back.any():
        q[back] = p[back]
        p[back] = shapely.line_interpolate_point(paths[back], np.maximum(s[back] - 0.5, 0.0))
    pc, qc = shapely.get_coordinates(p), shapely.get_coordinates(q)
    out = []
    for v, (px, py), (qx, qy) in zip(vehicles, pc.tolist(), qc.tolist(), strict=True):
        b = v.box
        out.append(Box3D(b.kind, px, py, math.atan2(qy - py, qx - px), b.length, b.width, b.height, b.z0, b.colour))
    return out


@dataclass(frozen=True)
class Paint:
    """Ground paint drawn by the renderer: white / yellow polygons (dashes, lines, zebra stripes)."""

    white: tuple[Polygon, ...]
    yellow: tuple[Polygon, ...]


@dataclass
class Town:
    """A map source plus what the renderer needs (ground areas, paint, boxes, moving vehicles)."""

    map: InMemoryMapSource
    roads: list[Road] = field(default_factory=list)
    road_area: Polygon | None = None  # union of road_segment and lane polygons
    walkway_area: Polygon | None = None
    paint: Paint = field(default_factory=lambda: Paint((), ()))
    boxes: list[Box3D] = field(default_factory=list)
    moving: list[MovingVehicle] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._paint_trees = tuple(
            shapely.STRtree(list(p)) if p else None for p in (self.paint.white, self.paint.yellow)
        )
        # curbs: the outline of the road area (= the boundary class), painted 0.16 m wide, in pieces
        self._curbs: list[Polygon] = []
        if self.road_area is not None and not self.road_area.is_empty:
            outline = shapely.boundary(self.road_area)
            pieces = shapely.get_parts(shapely.segmentize(outline, 10.0))
            lines = [LineString(c) for p in pieces for c in _windows(np.asarray(p.coords), 8)]
            self._curbs = list(shapely.buffer(np.array(lines, dtype=object), 0.08, cap_style="flat"))
        self._curb_tree = shapely.STRtree(self._curbs) if self._curbs else None

    @property
    def map_id(self) -> str:
        return self.map.map_id

    def curbs_in(self, region: Polygon) -> list[Polygon]:
        """Curb polygons (the road outline, 0.16 m wide) that intersect ``region``."""
        if self._curb_tree is None:
            return []
        return [self._curbs[i] for i in np.sort(self._curb_tree.query(region, predicate="intersects"))]

    def paint_in(self, region: Polygon) -> tuple[list[Polygon], list[Polygon]]:
        """White and yellow paint polygons that intersect ``region`` (global frame)."""
        out = []
        for polys, tree in zip((self.paint.white, self.paint.yellow), self._paint_trees, strict=True):
            out.append([] if tree is None else [polys[i] for i in np.sort(tree.query(region, predicate="intersects"))])
        return out[0], out[1]

    def boxes_at(self, t: float) -> list[Box3D]:
        """Static boxes plus the moving vehicles at time ``t`` (seconds)."""
        return self.boxes + moving_at(self.moving, t)


def _windows(coords: np.ndarray, n: int):
    """Overlapping runs of ``n + 1`` vertices of a polyline (so pieces share their end points)."""
    for i in range(0, max(len(coords) - 1, 1), n):
        piece = coords[i : i + n + 1]
        if len(piece) >= 2:
            yield piece


def _largest(geom) -> Polygon:
    """The largest polygon of a (multi)polygon result."""
    parts = [g for g in getattr(geom, "geoms", [geom]) if g.geom_type == "Polygon"]
    return max(parts, key=lambda g: g.area)


def _strip(line: LineString, d0: float, d1: float) -> Polygon:
    """Polygon between the offset curves at d0 and d1 (left positive) of ``line``."""
    a = line.offset_curve(d0)
    b = line.offset_curve(d1)
    poly = Polygon(list(a.coords) + list(b.coords)[::-1])
    return poly if poly.is_valid else poly.buffer(0)


def _dashes(line: LineString, dash: float, gap: float, width: float) -> list[Polygon]:
    out, s = [], 0.0
    while s < line.length:
        piece = substring(line, s, min(s + dash, line.length))
        if piece.length > 0.05:
            out.append(piece.buffer(width / 2, cap_style="flat"))
        s += dash + gap
    return out


def _zebra(centre: LineString, s_mid: float, half_width: float) -> tuple[Polygon, list[Polygon]]:
    """Crossing polygon across the road at arc length ``s_mid`` and its stripes (along the road)."""
    p = centre.interpolate(s_mid)
    q = centre.interpolate(min(s_mid + 0.5, centre.length))
    r = centre.interpolate(max(s_mid - 0.5, 0.0))
    yaw = math.atan2(q.y - r.y, q.x - r.x)
    c, s = math.cos(yaw), math.sin(yaw)

    def rect(u0: float, u1: float, v0: float, v1: float) -> Polygon:
        pts = [(p.x + c * u - s * v, p.y + s * u + c * v) for u, v in ((u0, v0), (u1, v0), (u1, v1), (u0, v1))]
        return Polygon(pts)

    d = CROSSING_DEPTH / 2
    crossing = rect(-d, d, -half_width, half_width)
    stripes = []
    v = -half_width + 0.25
    while v + 0.5 <= half_width - 0.2:
        stripes.append(rect(-d + 0.2, d - 0.2, v, v + 0.5))
        v += 1.0
    return crossing, stripes


def _grid_graph(rng: np.random.Generator, cfg: TownConfig) -> tuple[np.ndarray, list[tuple[int, int]]]:
    nx, ny = cfg.grid_nodes
    xs = np.cumsum([0.0] + [rng.uniform(*cfg.block_m) for _ in range(nx - 1)])
    ys = np.cumsum([0.0] + [rng.uniform(*cfg.block_m) for _ in range(ny - 1)])
    nodes = np.array([(x + rng.uniform(-6, 6), y + rng.uniform(-6, 6)) for y in ys for x in xs])
    edges = []
    for j in range(ny):
        for i in range(nx):
            k = j * nx + i
            if i + 1 < nx:
                edges.append((k, k + 1))
            if j + 1 < ny:
                edges.append((k, k + nx))
    degree = np.zeros(len(nodes), int)
    for a, b in edges:
        degree[a] += 1
        degree[b] += 1
    kept = []
    for a, b in rng.permutation(np.array(edges)).tolist():
        if rng.random() < cfg.drop_edge_prob and degree[a] > 2 and degree[b] > 2:
            degree[a] -= 1
            degree[b] -= 1
            continue
        kept.append((a, b))
    return nodes, sorted(kept)


def generate_town(seed: int, split: str, index: int, cfg: TownConfig = TownConfig()) -> Town:
    """Build town ``index`` of ``split``: a pure function of its arguments."""
    rng = np.random.default_rng(seed_for("town", seed, split, index))
    nodes, edges = _grid_graph(rng, cfg)
    lanes = {e: int(rng.integers(cfg.lanes_per_direction[0], cfg.lanes_per_direction[1] + 1)) for e in edges}
    width = {e: float(rng.uniform(*cfg.lane_width_m)) for e in edges}
    node_radius = np.zeros(len(nodes))
    for (a, b), n in lanes.items():
        node_radius[a] = max(node_radius[a], n * width[(a, b)] + 2.0)
        node_radius[b] = max(node_radius[b], n * width[(a, b)] + 2.0)
    degree = np.bincount(np.array(edges).ravel(), minlength=len(nodes))

    roads: list[Road] = []
    records: dict[str, list] = {
        k: [] for k in ("road_segment", "lane", "ped_crossing", "walkway", "road_divider", "lane_divider")
    }
    white: list[Polygon] = []
    yellow: list[Polygon] = []
    for a, b in edges:
        pa, pb = nodes[a], nodes[b]
        if rng.random() < cfg.curved_prob:
            mid = (pa + pb) / 2
            normal = np.array([-(pb - pa)[1], (pb - pa)[0]]) / np.linalg.norm(pb - pa)
            ctrl = mid + normal * rng.uniform(-0.18, 0.18) * np.linalg.norm(pb - pa)
            t = np.linspace(0, 1, 24)[:, None]
            pts = (1 - t) ** 2 * pa + 2 * (1 - t) * t * ctrl + t**2 * pb
        else:
            pts = np.stack([pa, pb])
        centre = LineString(pts)
        road = Road(a, b, centre, lanes[(a, b)], width[(a, b)], float(node_radius[a]), float(node_radius[b]))
        roads.append(road)
        hw = road.half_width
        records["road_segment"].append(centre.buffer(hw, cap_style="flat"))
        inner = substring(centre, road.trim_a, centre.length - road.trim_b)
        for k in range(road.lanes):
            for sign in (-1, 1):
                records["lane"].append(_strip(inner, sign * k * road.lane_width, sign * (k + 1) * road.lane_width))
        # markings stop before the crossings
        ca = road.trim_a + (CROSSING_DEPTH + 1.0 if degree[a] >= 3 else 0.0)
        cb = road.trim_b + (CROSSING_DEPTH + 1.0 if degree[b] >= 3 else 0.0)
        marked = substring(centre, ca, centre.length - cb)
        records["road_divider"].append(marked)
        yellow += [marked.offset_curve(d).buffer(0.06, cap_style="flat") for d in (-0.12, 0.12)]
        for k in range(1, road.lanes):
            for sign in (-1, 1):
                line = marked.offset_curve(sign * k * road.lane_width)
                records["lane_divider"].append(line)
                white += _dashes(line, 3.0, 6.0, 0.15)
        for end, deg, trim in ((0, degree[a], road.trim_a), (1, degree[b], road.trim_b)):
            if deg >= 3:
                s_mid = trim + CROSSING_DEPTH / 2 + 0.5 if end == 0 else centre.length - trim - CROSSING_DEPTH / 2 - 0.5
                crossing, stripes = _zebra(centre, s_mid, hw)
                body = records["road_segment"][-1]  # clip to the road (curved roads bend under the rectangle)
                records["ped_crossing"].append(_largest(crossing.intersection(body)))
                white += [_largest(p.intersection(body)) for p in stripes if p.intersects(body)]
    for k, (x, y) in enumerate(nodes):  # junction area: hull of the incident road ends
        disk = Point(x, y).buffer(node_radius[k] + 0.5, quad_segs=8)
        ends = [r.centre.buffer(r.half_width, cap_style="flat").intersection(disk) for r in roads if k in (r.a, r.b)]
        records["road_segment"].append(unary_union(ends).convex_hull)
    road_area = unary_union(records["road_segment"] + records["lane"])
    sidewalks = road_area.buffer(SIDEWALK, quad_segs=4)
    walkway = sidewalks.difference(road_area)
    records["walkway"] = [g for g in getattr(walkway, "geoms", [walkway]) if g.area > 1.0]

    boxes = _buildings(rng, roads, sidewalks) + _street_furniture(rng, roads, sidewalks)
    parked, moving = _vehicles(rng, roads, cfg)
    map_id = town_map_id(seed, split, index)
    return Town(
        map=InMemoryMapSource(map_id, records),
        roads=roads,
        road_area=road_area,
        walkway_area=walkway,
        paint=Paint(tuple(white), tuple(yellow)),
        boxes=boxes + parked,
        moving=moving,
    )


_BUILDING_COLOURS = ((176, 160, 140), (150, 150, 160), (190, 120, 100), (120, 110, 100), (200, 195, 180))
_CAR_COLOURS = ((200, 30, 30), (30, 60, 160), (220, 220, 220), (30, 30, 30), (120, 120, 130), (200, 170, 40))


def _side_slots(rng: np.random.Generator, road: Road, offset: float, spacing: tuple[float, float]):
    """Points at ``offset`` beside the road (both sides), spaced along it, with the road's heading."""
    inner = substring(road.centre, road.trim_a + 2, road.centre.length - road.trim_b - 2)
    for sign in (-1, 1):
        side = inner.offset_curve(sign * offset)
        s = rng.uniform(0, spacing[0])
        while s < side.length:
            p = side.interpolate(s)
            q = side.interpolate(min(s + 0.5, side.length))
            r = side.interpolate(max(s - 0.5, 0.0))
            yield sign, p.x, p.y, math.atan2(q.y - r.y, q.x - r.x), s
            s += rng.uniform(*spacing)


def _buildings(rng: np.random.Generator, roads: list[Road], sidewalks) -> list[Box3D]:
    placed: list[Polygon] = []
    keep_out = sidewalks.buffer(2.0)
    out = []
    for road in roads:
        for _sign, x, y, yaw, _s in _side_slots(rng, road, road.half_width + SIDEWALK + 9.0, (14.0, 24.0)):
            b = Box3D(
                "building",
                x,
                y,
                yaw,
                rng.uniform(9, 18),
                rng.uniform(8, 12),
                rng.uniform(4, 18),
                colour=_BUILDING_COLOURS[int(rng.integers(len(_BUILDING_COLOURS)))],
            )
            fp = b.footprint()
            if fp.intersects(keep_out) or any(fp.intersects(o) for o in placed):
                continue
            placed.append(fp)
            out.append(b)
    return out


def _street_furniture(rng: np.random.Generator, roads: list[Road], sidewalks) -> list[Box3D]:
    out = []
    for road in roads:
        for _sign, x, y, yaw, _s in _side_slots(rng, road, road.half_width + SIDEWALK - 0.6, (18.0, 35.0)):
            if rng.random() < 0.5:
                out.append(Box3D("pole", x, y, yaw, 0.25, 0.25, 6.0, colour=(110, 110, 115)))
            else:
                h = rng.uniform(2.0, 3.0)
                out.append(Box3D("tree_trunk", x, y, yaw, 0.35, 0.35, h, colour=(90, 65, 40)))
                c = rng.uniform(2.5, 4.0)
                out.append(Box3D("tree_crown", x, y, yaw, c, c, c, z0=h, colour=(60, 110, 45)))
    return out


def _vehicle_box(rng: np.random.Generator) -> Box3D:
    if rng.random() < 0.15:
        return Box3D("truck", 0, 0, 0, rng.uniform(7, 10), 2.5, rng.uniform(2.8, 3.5), colour=(230, 230, 225))
    return Box3D(
        "vehicle",
        0,
        0,
        0,
        rng.uniform(4.0, 4.9),
        rng.uniform(1.7, 1.95),
        rng.uniform(1.4, 1.7),
        colour=_CAR_COLOURS[int(rng.integers(len(_CAR_COLOURS)))],
    )


def _vehicles(rng: np.random.Generator, roads: list[Road], cfg: TownConfig) -> tuple[list[Box3D], list[MovingVehicle]]:
    parked, moving = [], []
    for road in roads:
        length = road.centre.length - road.trim_a - road.trim_b
        if length < 20:
            continue
        spacing = (100.0 / max(cfg.parked_per_100m, 1e-3), 200.0 / max(cfg.parked_per_100m, 1e-3))
        for _sign, x, y, yaw, _s in _side_slots(rng, road, road.half_width - 1.1, spacing):
            b = _vehicle_box(rng)
            parked.append(Box3D(b.kind, x, y, yaw, b.length, b.width, b.height, colour=b.colour))
        for forward in (True, False):
            count = rng.poisson(cfg.moving_per_100m * length / 100.0 / 2)
            for _ in range(count):
                lane = int(rng.integers(0, road.lanes))
                path = road.lane_centre(lane, forward)
                moving.append(MovingVehicle(path, rng.uniform(0, path.length), rng.uniform(4, 12), _vehicle_box(rng)))
    return parked, moving


def flat_town(
    map_id: str, extent: float = 80.0, white: list[Polygon] | None = None, boxes: list[Box3D] | None = None
) -> Town:
    """A test town: one square road of side ``2 extent`` around the origin with the given paint and boxes."""
    road = box(-extent, -extent, extent, extent)
    records = {"road_segment": [road], "lane": [], "ped_crossing": [], "road_divider": [], "lane_divider": []}
    return Town(
        map=InMemoryMapSource(map_id, records),
        road_area=road,
        walkway_area=Polygon(),
        paint=Paint(tuple(white or []), ()),
        boxes=list(boxes or []),
    )
