"""The contract test suite that every :class:`~bimapper.maps.MapSource` must pass.

Use it from a test module (needs the ``dev`` extra for pytest)::

    from bimapper.maps.contract import MapSourceContract

    class TestMySource(MapSourceContract):
        @pytest.fixture(scope="class")
        @classmethod
        def map_source(cls):
            return build_my_source()

The suite checks the interface against brute force over ``geometries(layer)``: a query returns
exactly the records that intersect the box, unclipped, in the global frame, for axis-aligned and
rotated boxes; bad layers and boxes give ``MapSourceError``. The source under test needs at
least one record in some layer.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.affinity import rotate
from shapely.geometry import box as make_box

from bimapper.errors import MapSourceError
from bimapper.maps.source import LAYERS, LINE_LAYERS, POLYGON_LAYERS, REQUIRED_LAYERS, MapSource

__all__ = ["MapSourceContract", "query_boxes"]


def query_boxes(source: MapSource, count: int = 24, seed: int = 0) -> list:
    """Boxes over the source's extent: the whole map, ego-patch-sized rotated boxes, thin slivers."""
    xmin, ymin, xmax, ymax = source.bounds
    rng = np.random.default_rng(seed)
    boxes = [make_box(xmin - 1, ymin - 1, xmax + 1, ymax + 1)]
    for i in range(count):
        cx, cy = rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)
        half_l, half_w = (30.0, 15.0) if i % 3 else (rng.uniform(0.5, 5), rng.uniform(0.05, 0.5))
        patch = make_box(cx - half_l, cy - half_w, cx + half_l, cy + half_w)
        boxes.append(rotate(patch, rng.uniform(-180, 180), origin=(cx, cy)))
    return boxes


def _keys(geoms: list) -> list[bytes]:
    return sorted(g.wkb for g in geoms)


class MapSourceContract:
    """Base class of the shared suite; subclasses provide a ``map_source`` fixture."""

    @pytest.fixture(scope="class")
    @classmethod
    def map_source(cls) -> MapSource:  # pragma: no cover - overridden
        raise NotImplementedError("a MapSourceContract subclass must define the map_source fixture")

    def test_map_id_is_stable_string(self, map_source: MapSource) -> None:
        assert isinstance(map_source.map_id, str) and map_source.map_id
        assert map_source.map_id == map_source.map_id

    def test_serves_the_layer_vocabulary(self, map_source: MapSource) -> None:
        layers = map_source.layers
        assert set(REQUIRED_LAYERS) <= set(layers) <= set(LAYERS)
        assert sum(len(map_source.geometries(layer)) for layer in layers) > 0

    def test_records_have_layer_types_and_lie_in_bounds(self, map_source: MapSource) -> None:
        xmin, ymin, xmax, ymax = map_source.bounds
        assert xmin < xmax and ymin < ymax
        for layer in map_source.layers:
            allowed = ("Polygon", "MultiPolygon") if layer in POLYGON_LAYERS else ("LineString", "MultiLineString")
            assert layer in POLYGON_LAYERS or layer in LINE_LAYERS
            for g in map_source.geometries(layer):
                assert g.geom_type in allowed, (layer, g.geom_type)
                assert not g.is_empty and (g.is_valid or layer in map_source.raw_layers), layer
                gx0, gy0, gx1, gy1 = g.bounds
                assert all(math.isfinite(v) for v in g.bounds)
                assert gx0 >= xmin - 1e-6 and gy0 >= ymin - 1e-6 and gx1 <= xmax + 1e-6 and gy1 <= ymax + 1e-6

    def test_query_equals_brute_force(self, map_source: MapSource) -> None:
        for layer in map_source.layers:
            records = map_source.geometries(layer)
            for box in query_boxes(map_source):
                expected = [g for g in records if g.intersects(box)]
                got = map_source.query(layer, box)
                assert _keys(got) == _keys(expected), (layer, box.wkt)

    def test_query_returns_unclipped_records(self, map_source: MapSource) -> None:
        checked = 0
        for layer in map_source.layers:
            for g in map_source.geometries(layer)[:5]:
                px, py = g.representative_point().coords[0]  # a point on the record itself
                small = make_box(px - 0.05, py - 0.05, px + 0.05, py + 0.05)
                if small.contains(g):
                    continue
                got = map_source.query(layer, small)
                # the record comes back whole, although it reaches beyond the box
                assert any(h.equals_exact(g, 0.0) for h in got), layer
                checked += 1
        assert checked > 0, "no record larger than a 10 cm box to check clipping on"

    def test_query_far_away_is_empty(self, map_source: MapSource) -> None:
        xmin, ymin, xmax, ymax = map_source.bounds
        far = make_box(xmax + 1e4, ymax + 1e4, xmax + 1e4 + 60, ymax + 1e4 + 30)
        for layer in map_source.layers:
            assert map_source.query(layer, far) == []

    def test_query_is_repeatable_and_not_aliased(self, map_source: MapSource) -> None:
        box = query_boxes(map_source)[0]
        for layer in map_source.layers:
            first = map_source.query(layer, box)
            first.clear()
            assert _keys(map_source.query(layer, box)) == _keys(map_source.geometries(layer))

    def test_unknown_layer_is_an_error_naming_it(self, map_source: MapSource) -> None:
        box = query_boxes(map_source)[0]
        with pytest.raises(MapSourceError, match="no_such_layer"):
            map_source.query("no_such_layer", box)

    def test_non_polygon_box_is_an_error(self, map_source: MapSource) -> None:
        with pytest.raises(MapSourceError, match="Polygon"):
            map_source.query(REQUIRED_LAYERS[0], shapely.Point(0, 0))
