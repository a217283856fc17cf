"""Invalid map polygons in a devkit map, handled as the HDMapNet protocol (through the devkit explorer) does."""

import json
import logging

import numpy as np
import pytest
from shapely.geometry import LineString

from bimapper.gt.vectors import MapVectorizer
from bimapper.nuscenes import NuScenesMapSource

MAP = "singapore-onenorth"
BOWTIE = [(0.0, 0.0), (10.0, 2.0), (10.0, 0.0), (0.0, 2.0)]  # self-intersecting: its long edges are the diagonals


def _add_polygon(tables, layer, coords, offset, extra):
    nodes = []
    for i, (x, y) in enumerate(coords):
        token = f"test-{layer}-node-{i}"
        tables["node"].append({"token": token, "x": x + offset[0], "y": y + offset[1]})
        nodes.append(token)
    tables["polygon"].append({"token": f"test-{layer}-polygon", "exterior_node_tokens": nodes, "holes": []})
    tables[layer].append({"token": f"test-{layer}", "polygon_token": f"test-{layer}-polygon", **extra})


@pytest.fixture(scope="module")
def broken_root(export_root, tmp_path_factory):
    """The export's map with a bow-tie road_segment and a bow-tie ped_crossing added far from the town."""
    root = tmp_path_factory.mktemp("broken-map")
    (root / "maps" / "expansion").mkdir(parents=True)
    tables = json.loads((export_root / "maps" / "expansion" / f"{MAP}.json").read_text())
    offset = (5.0, 5.0)  # below every exported record (the export adds a large offset)
    _add_polygon(tables, "road_segment", BOWTIE, offset, {"is_intersection": False, "drivable_area_token": ""})
    _add_polygon(tables, "ped_crossing", [(x, y + 20) for x, y in BOWTIE], offset, {"road_segment_token": None})
    (root / "maps" / "expansion" / f"{MAP}.json").write_text(json.dumps(tables))
    return root, offset, tables


def test_invalid_road_polygons_are_skipped_and_counted_by_default(broken_root, caplog):
    root, _, tables = broken_root
    with caplog.at_level(logging.WARNING):
        source = NuScenesMapSource(root, MAP)
    assert source.invalid == {"road_segment": ["test-road_segment"], "ped_crossing": ["test-ped_crossing"]}
    assert len(source.geometries("road_segment")) == len(tables["road_segment"]) - 1  # skipped, as the explorer
    assert "1 invalid road_segment polygon(s) skipped" in caplog.text
    assert "1 invalid ped_crossing polygon(s) served as stored" in caplog.text


def test_repair_mode_keeps_the_road_polygon_repaired(broken_root):
    root, _, tables = broken_root
    source = NuScenesMapSource(root, MAP, invalid_polygons="repair")
    roads = source.geometries("road_segment")
    assert len(roads) == len(tables["road_segment"])
    assert roads[-1].geom_type == "MultiPolygon" and roads[-1].is_valid  # the two triangles of the bow tie


def test_an_invalid_crossing_gives_the_two_longest_edges_of_its_own_exterior(broken_root):
    # the repair would split the bow tie into two triangles (a MultiPolygon), and its edges were dropped
    root, offset, _ = broken_root
    source = NuScenesMapSource(root, MAP)
    pose = np.eye(4)
    pose[:2, 3] = offset[0] + 5.0, offset[1] + 21.0  # the crossing's centre, ego axes = global axes
    crossings = [v.points for v in MapVectorizer(source).vectors(pose, (-30, 30, -15, 15)) if v.cls == 2]
    assert len(crossings) == 2
    # both diagonals, in HDMapNet's order (ascending argsort of squared lengths, the last two: with the
    # tie, ring edge 0 then edge 2), each resampled from its start
    length = LineString(BOWTIE[2:4]).length  # 10.198 m: points at 0..10 m
    for points, (a, b) in zip(crossings, [(BOWTIE[0], BOWTIE[1]), (BOWTIE[2], BOWTIE[3])], strict=True):
        a, b = np.array(a) - (5.0, 1.0), np.array(b) - (5.0, 1.0)
        expected = a + np.arange(11)[:, None] / length * (b - a)
        np.testing.assert_allclose(points, expected, atol=1e-6)


def test_unknown_mode_is_an_error_naming_the_key(export_root):
    with pytest.raises(Exception, match="data.nuscenes.invalid_polygons"):
        NuScenesMapSource(export_root, MAP, invalid_polygons="fix")
