import numpy as np
import pytest
import shapely
from shapely.ops import unary_union

from bimapper.maps.contract import MapSourceContract
from bimapper.synthetic.dataset import synthetic_map
from bimapper.synthetic.town import generate_town


@pytest.fixture(scope="module")
def towns():
    return [generate_town(0, "train", i) for i in range(3)]


class TestSyntheticTownMapSource(MapSourceContract):
    @pytest.fixture(scope="class")
    @classmethod
    def map_source(cls):
        return generate_town(0, "val", 0).map


def test_roads_lanes_and_junctions(towns):
    widths, lanes, degrees, curved = [], [], [], 0
    for town in towns:
        for r in town.roads:
            widths.append(r.lane_width)
            lanes.append(r.lanes)
            curved += len(r.centre.coords) > 2
        ends = np.array([(r.a, r.b) for r in town.roads]).ravel()
        degrees += list(np.bincount(ends))
    assert 2.8 <= min(widths) and max(widths) <= 3.8
    assert set(lanes) == {1, 2, 3}
    assert 3 in degrees and 4 in degrees  # 3- and 4-way intersections
    assert curved > 0


def test_curbs_are_the_outline_of_road_segments_and_lanes(towns):
    for town in towns:
        m = town.map
        union = unary_union(m.geometries("road_segment") + m.geometries("lane"))
        assert union.symmetric_difference(town.road_area).area < 1e-6
        # sidewalks border the road area and do not overlap it
        assert town.walkway_area.intersection(town.road_area).area < 1e-6
        assert town.walkway_area.distance(town.road_area) < 1e-6


def test_markings_and_crossings(towns):
    town = towns[0]
    m = town.map
    assert len(m.geometries("road_divider")) == len(town.roads)  # every road is two-way
    multi_lane = sum(r.lanes > 1 for r in town.roads)
    assert len(m.geometries("lane_divider")) == sum(2 * (r.lanes - 1) for r in town.roads) and multi_lane
    assert len(m.geometries("ped_crossing")) > 0
    for crossing in m.geometries("ped_crossing"):
        assert crossing.within(town.road_area.buffer(0.01))
    for line in m.geometries("road_divider") + m.geometries("lane_divider"):
        assert line.within(town.road_area.buffer(0.01))
    # buildings stand off the road and sidewalk
    for b in town.boxes:
        if b.kind == "building":
            assert not b.footprint().intersects(town.road_area)


def test_towns_are_deterministic_and_splits_differ():
    a, b = generate_town(3, "train", 1), generate_town(3, "train", 1)
    for layer in a.map.layers:
        assert [g.wkb for g in a.map.geometries(layer)] == [g.wkb for g in b.map.geometries(layer)]
    other = generate_town(3, "val", 1)
    assert not shapely.equals(a.road_area, other.road_area)
    assert synthetic_map("synth-s3-train-t1").map_id == "synth-s3-train-t1"
