import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString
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


def test_moving_vehicles_advance_along_their_path_wrap_and_head_along_it_at_its_end():
    from bimapper.synthetic.town import Box3D, MovingVehicle, moving_at

    box = Box3D("car", 0.0, 0.0, 0.0, 4.0, 2.0, 1.5)
    east = MovingVehicle(LineString([(0, 0), (10, 0)]), s0=2.0, speed=1.0, box=box)
    north = MovingVehicle(LineString([(5, 5), (5, 25)]), s0=0.0, speed=2.0, box=box)
    a, b = moving_at([east, north], 3.0)
    assert (a.x, a.y, a.yaw) == (5.0, 0.0, 0.0)
    assert (b.x, b.y) == (5.0, 11.0) and b.yaw == pytest.approx(math.pi / 2)
    assert east.at(9.0).x == pytest.approx(1.0)  # 11 m along a 10 m path: wrapped to 1 m
    end = moving_at([MovingVehicle(LineString([(0, 0), (10, 0)]), s0=10.0, speed=0.0, box=box)], 0.0)[0]
    assert end.x == pytest.approx(0.0) and end.yaw == 0.0  # s = 10 wraps to 0 on a 10 m path
    last = MovingVehicle(LineString([(0, 0), (0, -10)]), s0=9.9, speed=0.0, box=box).at(0.0)
    assert last.y == pytest.approx(-9.9) and last.yaw == pytest.approx(-math.pi / 2)  # the last 0.5 m's heading
    assert (a.length, a.width, a.height, a.kind) == (4.0, 2.0, 1.5, "car") and moving_at([], 1.0) == []
