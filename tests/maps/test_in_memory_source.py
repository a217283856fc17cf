import pytest
from shapely.geometry import LineString, MultiLineString, Point, Polygon, box

from bimapper.errors import MapSourceError
from bimapper.maps import InMemoryMapSource
from bimapper.maps.contract import MapSourceContract


def small_town() -> dict:
    """Two crossing roads with lanes, a zebra crossing and dividers, drawn by hand (metres)."""
    return {
        "road_segment": [box(0, -4, 200, 4), box(96, -100, 104, 100)],
        "lane": [box(0, -4, 96, 0), box(0, 0, 96, 4), Polygon([(104, -4), (200, -4), (200, 4), (104, 4)])],
        "ped_crossing": [box(90, -4, 94, 4)],
        "road_divider": [LineString([(0, 0), (90, 0)]), LineString([(100, -100), (100, -6)])],
        "lane_divider": [MultiLineString([[(0, 2), (10, 2)], [(13, 2), (23, 2)]])],
    }


class TestInMemoryMapSource(MapSourceContract):
    @pytest.fixture(scope="class")
    @classmethod
    def map_source(cls):
        return InMemoryMapSource("hand-town", small_town())


def test_query_finds_records_through_the_index():
    source = InMemoryMapSource("hand-town", small_town())
    hits = source.query("road_segment", box(150, -1, 151, 1))  # only the east-west road
    assert len(hits) == 1 and hits[0].bounds == (0.0, -4.0, 200.0, 4.0)  # whole, not clipped
    assert source.query("ped_crossing", box(0, 50, 10, 60)) == []
    assert source.layers == ("road_segment", "lane", "ped_crossing", "road_divider", "lane_divider")
    assert source.bounds == (0.0, -100.0, 200.0, 100.0)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"lane": [LineString([(0, 0), (1, 1)])]}, r"lane\[0\] must be one of \('Polygon', 'MultiPolygon'\)"),
        ({"road_divider": [box(0, 0, 1, 1)]}, r"road_divider\[0\] must be one of \('LineString'"),
        ({"lane": [Polygon([(0, 0), (2, 2), (2, 0), (0, 2)])]}, r"lane\[0\] is empty or invalid \(Self-intersection"),
        ({"crosswalk": []}, r"unknown layer\(s\) \['crosswalk'\]"),
    ],
)
def test_bad_records_name_layer_and_index(change, message):
    with pytest.raises(MapSourceError, match=message):
        InMemoryMapSource("bad", {**small_town(), **change})


def test_missing_layer_and_bad_queries():
    records = small_town()
    del records["lane_divider"]
    with pytest.raises(MapSourceError, match=r"missing layer\(s\) \['lane_divider'\]"):
        InMemoryMapSource("bad", records)
    source = InMemoryMapSource("hand-town", small_town())
    with pytest.raises(MapSourceError, match="no layer 'walkway'"):
        source.query("walkway", box(0, 0, 1, 1))
    with pytest.raises(MapSourceError, match="non-empty shapely Polygon, got Point"):
        source.query("lane", Point(1, 1))


class _ClippingSource(InMemoryMapSource):
    def query(self, layer, box):
        return [g.intersection(box) for g in super().query(layer, box)]


class _IndexlessSource(InMemoryMapSource):
    def query(self, layer, box):
        self._check_query(layer, box)
        return self.geometries(layer)  # ignores the box


def test_the_contract_catches_broken_sources():
    suite = MapSourceContract()
    with pytest.raises(AssertionError):
        suite.test_query_returns_unclipped_records(_ClippingSource("clip", small_town()))
    with pytest.raises(AssertionError):
        suite.test_query_equals_brute_force(_IndexlessSource("all", small_town()))
    with pytest.raises(AssertionError):
        suite.test_query_far_away_is_empty(_IndexlessSource("all", small_town()))
