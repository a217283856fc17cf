"""BEV ground truth against hand-drawn expectations (default grid: x [-30, 30], y [-15, 15], 0.15 m)."""

import numpy as np
from shapely.geometry import LineString, box

from bimapper.geometry import BEVGrid
from bimapper.gt.raster import rasterise
from bimapper.gt.vectors import MapVectorizer, resample_line
from bimapper.maps import InMemoryMapSource

GRID = BEVGrid.nuscenes()
EGO = np.eye(4)


def _map(**layers):
    records = {k: [] for k in ("road_segment", "lane", "ped_crossing", "road_divider", "lane_divider")}
    records.update(layers)
    if not any(records.values()):
        records["road_segment"] = [box(1000, 1000, 1001, 1001)]  # a map needs a record; far away
    return InMemoryMapSource("hand", records)


def _raster(source, pose=EGO):
    return rasterise(MapVectorizer(source).vectors(pose, GRID.extent), GRID)


def test_resampling_drops_the_end_point():
    assert resample_line(LineString([(0, 0), (3, 0)])).tolist() == [[0, 0], [1, 0], [2, 0]]
    assert resample_line(LineString([(0, 0), (2.5, 0)])).tolist() == [[0, 0], [1, 0], [2, 0]]
    assert resample_line(LineString([(0, 0), (0.6, 0)])).tolist() == [[0, 0]]  # < 1 m: one point, dropped later


def test_straight_divider_rows_by_hand():
    index, inst = _raster(_map(road_divider=[LineString([(-40, 0), (40, 0)])]))
    # clipped to x in [-30, 30], resampled at x = -30 ... 29 (30 is dropped);
    # y = 0 -> row floor(15 / 0.15) = 100; thickness 5 paints rows 97..103; x = 29 -> col 393, caps reach 396
    rows, cols = np.nonzero(index == 1)
    assert rows.min() == 97 and rows.max() == 103
    assert cols.min() == 0 and cols.max() == 396
    assert (index[97:104, 3:394] == 1).all()
    assert set(np.unique(index)) == {0, 1}
    assert set(np.unique(inst[index == 1])) == {1} and (inst[index == 0] == 0).all()


def test_crossing_contributes_its_two_long_sides_only():
    crossing = box(8, -5, 12, 5)  # 4 m along x, 10 m across: the long sides are x = 8 and x = 12
    index, _ = _raster(_map(ped_crossing=[crossing]))
    cols = np.nonzero((index == 2).any(axis=0))[0]
    left, right = int((8 + 30) / 0.15), int((12 + 30) / 0.15)  # 253, 280
    assert cols.min() == left - 3 and cols.max() == right + 3
    assert not (index[:, left + 4 : right - 3] == 2).any()  # nothing between the two sides
    rows = np.nonzero((index == 2).any(axis=1))[0]
    assert rows.min() == int((-5 + 15) / 0.15) - 3  # the short sides are not drawn, the long ones end in caps


def test_road_touching_the_patch_edge_has_no_boundary_at_the_edge():
    index, _ = _raster(_map(road_segment=[box(-40, -5, 40, 5)]))
    b = index == 3
    top, bottom = int((5 + 15) / 0.15), int((-5 + 15) / 0.15)  # rows of y = +5, -5: 133, 66
    assert b[top].any() and b[bottom].any()
    # no vertical boundary along the patch edges x = -30 / 30 (clipped 0.2 m inside): rows between the curbs
    assert not b[bottom + 4 : top - 3, :].any()


def test_divider_under_a_boundary_is_erased_within_the_band_only():
    road = box(-40, -40, 40, 5)  # its top edge y = 5 is a boundary
    under = LineString([(-10, 5.0), (10, 5.0)])  # on the boundary: erased
    # 2 px away: its 7 px (rows 132..138) lie inside the boundary's 11 px band (rows 128..138): erased
    near = LineString([(-10, 5.3), (10, 5.3)])
    away = LineString([(-10, 8.0), (10, 8.0)])  # 20 px away: kept
    index, _ = _raster(_map(road_segment=[road], road_divider=[under, near, away]))
    div_rows = np.nonzero((index == 1).any(axis=1))[0]
    row_away = int((8 + 15) / 0.15)
    assert div_rows.min() == row_away - 3 and div_rows.max() == row_away + 3
    assert (index[133] == 3).any()
    # 3 px away the divider's outermost row (139) leaves the band and survives (the protocol's rule)
    index, _ = _raster(_map(road_segment=[road], road_divider=[LineString([(-10, 5.45), (10, 5.45)])]))
    assert np.nonzero((index == 1).any(axis=1))[0].tolist() == [139]


def test_line_leaving_and_reentering_the_patch_is_clipped():
    line = LineString([(0, 0), (0, 20), (10, 20), (10, 0)])  # leaves at y = 15 and comes back
    index, _ = _raster(_map(lane_divider=[line]))
    div = index == 1
    col0, col10 = int(30 / 0.15), int(40 / 0.15)  # 200, 266
    assert div[:, col0].any() and div[:, col10].any()
    assert not div[:, col0 + 4 : col10 - 3].any()  # the part outside the patch is not drawn
    vectors = MapVectorizer(_map(lane_divider=[line])).vectors(EGO, GRID.extent)
    assert len(vectors) == 2


def test_empty_map_is_all_background():
    index, inst = _raster(_map())
    assert (index == 0).all() and (inst == 0).all()


def test_pose_rotates_the_patch():
    # ego at (100, 50) facing +y (yaw 90 deg): a global line along y through the ego is along ego x
    pose = np.eye(4)
    pose[:2, :2] = [[0, -1], [1, 0]]
    pose[:2, 3] = (100, 50)
    index, _ = _raster(_map(road_divider=[LineString([(100, 0), (100, 100)])]), pose)
    rows = np.nonzero((index == 1).any(axis=1))[0]
    assert rows.min() == 97 and rows.max() == 103


def test_boundary_runs_with_the_road_on_its_right_as_hdmapnet_orients_it():
    # HDMapNet (vector_map.py) sets exterior rings clockwise: for a road x in [-40, 40], y in [-5, 5]
    # the top curb runs towards +x and the bottom curb towards -x, each starting where it enters the
    # patch shrunk by 0.2 m (x = -29.8 resp. +29.8); 59.6 m long -> points at 0..59 m, the tail dropped.
    vectors = MapVectorizer(_map(road_segment=[box(-40, -5, 40, 5)])).vectors(EGO, GRID.extent)
    curbs = {round(float(v.points[0, 1])): v.points for v in vectors if v.cls == 3}
    assert sorted(curbs) == [-5, 5]
    k = np.arange(60)
    np.testing.assert_allclose(curbs[5], np.stack([-29.8 + k, np.full(60, 5.0)], 1), atol=1e-9)
    np.testing.assert_allclose(curbs[-5], np.stack([29.8 - k, np.full(60, -5.0)], 1), atol=1e-9)


def test_closed_rings_are_clockwise_outside_and_counter_clockwise_around_holes():
    # a square road 20 x 20 m with a 4 x 4 m hole, entirely inside the patch: the exterior starts at
    # its lexicographically smallest vertex (-10, -10) and goes clockwise (up the left side first);
    # the hole's ring starts at (-2, -2) and goes counter-clockwise (right along its bottom first)
    road = box(-10, -10, 10, 10).difference(box(-2, -2, 2, 2))
    vectors = [v.points for v in MapVectorizer(_map(road_segment=[road])).vectors(EGO, GRID.extent) if v.cls == 3]
    outer = next(p for p in vectors if len(p) == 80)
    hole = next(p for p in vectors if len(p) == 16)
    np.testing.assert_allclose(outer[:3], [[-10, -10], [-10, -9], [-10, -8]], atol=1e-9)
    np.testing.assert_allclose(outer[20:22], [[-10, 10], [-9, 10]], atol=1e-9)
    np.testing.assert_allclose(hole[:3], [[-2, -2], [-1, -2], [0, -2]], atol=1e-9)
    np.testing.assert_allclose(hole[4:6], [[2, -2], [2, -1]], atol=1e-9)
