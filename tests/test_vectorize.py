"""The vectoriser: any BEV segmentation to polylines, against hand-drawn rasters; and eval's vector AP."""

import json

import cv2
import numpy as np
import pytest

from bimapper.data.classes import get_class_set
from bimapper.geometry import BEVGrid
from bimapper.vectors import vectorize

GRID = BEVGrid((-30.0, 30.0, 0.375), (-15.0, 15.0, 0.375))  # 80 x 160 cells, rows = ego y, cols = ego x
CLASSES = get_class_set("nuscenes-map")


def _cell(x: float, y: float) -> tuple[int, int]:
    """(col, row) of the cell containing ego (x, y)."""
    return int((x + 30.0) / 0.375), int((y + 15.0) / 0.375)


def _probs() -> np.ndarray:
    return np.zeros((4, *GRID.shape), np.float32)


def test_a_drawn_line_becomes_one_polyline_with_its_end_points_and_its_score():
    probs = _probs()
    cv2.line(probs[1], _cell(-10, 3), _cell(10, 3), 0.9, 2)
    (line,) = vectorize(probs, GRID, CLASSES)
    assert line.cls == 1 and line.score == pytest.approx(0.9)
    ends = sorted([tuple(line.points[0]), tuple(line.points[-1])])
    assert ends[0] == pytest.approx((-10.0, 3.0), abs=0.6) and ends[1] == pytest.approx((10.0, 3.0), abs=0.6)
    assert np.abs(line.points[:, 1] - 3.0).max() < 0.6  # straight: simplified to a few points on y = 3
    assert len(line.points) <= 4
    probs[1, :, : probs.shape[2] // 2] *= 0.6  # the left half fainter: a lower score
    assert vectorize(probs, GRID, CLASSES)[0].score < 0.9


def test_a_junction_splits_the_skeleton_into_branches_that_meet():
    probs = _probs()
    cv2.line(probs[3], _cell(-12, 0), _cell(12, 0), 1.0, 2)
    cv2.line(probs[3], _cell(0, 0), _cell(0, 12), 1.0, 2)
    lines = vectorize(probs, GRID, CLASSES)
    assert len(lines) == 3 and all(p.cls == 3 for p in lines)
    near = [min(np.linalg.norm(p.points[[0, -1]] - np.array([0.0, 0.0]), axis=1)) for p in lines]
    assert max(near) < 1.0  # every branch reaches the junction
    lengths = sorted(float(np.linalg.norm(np.diff(p.points, axis=0), axis=1).sum()) for p in lines)
    assert lengths == pytest.approx([12.0, 12.0, 12.0], abs=1.2)


def test_crossings_as_edges_or_as_closed_outlines_and_small_blobs_dropped():
    probs = _probs()
    cv2.rectangle(probs[2], _cell(4, -4), _cell(8, 4), 0.8, -1)  # a filled 4 x 8 m crossing blob
    probs[1, 10, 10] = 1.0  # a one-cell divider speck: shorter than 2 m
    outline = [p for p in vectorize(probs, GRID, CLASSES, crossings="outline") if p.cls == 2]
    assert len(outline) == 1 and np.allclose(outline[0].points[0], outline[0].points[-1])
    xs, ys = outline[0].points[:, 0], outline[0].points[:, 1]
    assert (xs.min(), xs.max(), ys.min(), ys.max()) == pytest.approx((4.0, 8.0, -4.0, 4.0), abs=0.6)
    assert outline[0].score == pytest.approx(0.8)
    edges = vectorize(probs, GRID, CLASSES)  # default: a line class (the blob's skeleton)
    assert all(p.cls == 2 for p in edges) and not np.allclose(edges[0].points[0], edges[0].points[-1])
    with pytest.raises(ValueError, match="expected \\(C, 80, 160\\)"):
        vectorize(probs[:, :10], GRID, CLASSES)


def test_eval_reports_vector_ap_and_the_ground_truth_scores_near_one(tmp_path):
    from bimapper.cli import main

    out = tmp_path / "eval"
    sets = ["--set", "data.synthetic.scenes={train: 1, val: 2, test: 1}", "--set", "data.synthetic.frames=3"]
    assert main(["eval", "--gt-as-pred", "--config", "synthetic-demo", *sets, "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    v = m["vector"]
    assert v["source"] == "vectoriser" and v["thresholds"] == [0.5, 1.0, 1.5]
    assert set(v["ap"]) == {"divider", "ped_crossing", "boundary"} and v["map"] > 0.85
    assert v["hdmapnet"]["thresholds"] == [0.2, 0.5, 1.0] and v["hdmapnet"]["map"] > 0.85  # its own AP too
    md = (out / "metrics.md").read_text()
    assert "Vector AP" in md and "HDMapNet's own AP" in md
