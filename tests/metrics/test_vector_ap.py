"""Vector AP (MapTR's protocol) against hand-computed numbers."""

import json

import numpy as np
import pytest

from bimapper.metrics.vector_ap import (
    Polyline,
    VectorAPAccumulator,
    average_precision,
    chamfer_distance,
    match_sample,
    resample_polyline,
)

CLASSES = {1: "divider", 2: "ped_crossing", 3: "boundary"}


def _line(y: float = 0.0, x0: float = 0.0, x1: float = 20.0) -> np.ndarray:
    return np.array([[x0, y], [x1, y]])


def _ap(pred, gt, thresholds=(0.5, 1.0, 1.5)):
    acc = VectorAPAccumulator(CLASSES, thresholds)
    for p, g in zip(pred, gt, strict=True):
        acc.update(p, g)
    return acc.compute()


def test_resampling_is_even_by_arc_length_and_chamfer_of_a_shift_is_the_shift():
    pts = resample_polyline(np.array([[0, 0], [10, 0], [10, 10]]), 5)  # 20 m long: every 5 m
    assert np.allclose(pts, [[0, 0], [5, 0], [10, 0], [10, 5], [10, 10]])
    assert chamfer_distance(resample_polyline(_line()), resample_polyline(_line(0.7))) == pytest.approx(0.7)
    assert resample_polyline(np.array([[3.0, 4.0], [3.0, 4.0]]), 4).tolist() == [[3.0, 4.0]] * 4


def test_a_perfect_prediction_has_ap_1_and_a_0_7_m_shift_matches_at_1_and_1_5_not_0_5():
    gt = [[Polyline(1, _line()), Polyline(3, _line(5.0))]]
    perfect = _ap([[Polyline(1, _line(), 0.9), Polyline(3, _line(5.0), 0.8)]], gt)
    assert perfect["ap"]["divider"] == {"0.5": 1.0, "1": 1.0, "1.5": 1.0} and perfect["map"] == 1.0
    assert perfect["ap_class"]["ped_crossing"] is None  # no ground truth: no AP (JSON null), not in the mean
    shifted = _ap([[Polyline(1, _line(0.7), 0.9)]], [[Polyline(1, _line())]])
    assert shifted["ap"]["divider"] == {"0.5": 0.0, "1": 1.0, "1.5": 1.0}
    assert shifted["ap_class"]["divider"] == pytest.approx(2 / 3) and shifted["map"] == pytest.approx(2 / 3)


def test_a_duplicate_is_a_false_positive():
    a, b = _line(0.0), _line(8.0)
    # scores 0.9 (A), 0.8 (A again), 0.7 (B): TP, FP, TP -> precision 1, 1/2, 2/3 at recall 1/2, 1/2, 1
    assert match_sample([a, a, b], np.array([0.9, 0.8, 0.7]), [a, b], 1.0).tolist() == [True, False, True]
    got = _ap([[Polyline(1, a, 0.9), Polyline(1, a, 0.8), Polyline(1, b, 0.7)]], [[Polyline(1, a), Polyline(1, b)]])
    # monotone precision: 1 up to recall 1/2, then 2/3 up to 1 -> 0.5 * 1 + 0.5 * 2/3
    assert got["ap"]["divider"]["1"] == pytest.approx(0.5 + 0.5 * 2 / 3)
    # the duplicate matched to its nearest ground truth even when another one is within the threshold
    near = _line(0.6)
    assert match_sample([a, a], np.array([0.9, 0.8]), [a, near], 1.0).tolist() == [True, False]


def test_a_low_score_false_positive_ranked_last_leaves_ap_at_full_recall_unchanged():
    gt = [[Polyline(1, _line()), Polyline(1, _line(6.0))]]
    clean = _ap([[Polyline(1, _line(), 0.9), Polyline(1, _line(6.0), 0.8)]], gt)
    extra = _ap([[Polyline(1, _line(), 0.9), Polyline(1, _line(6.0), 0.8), Polyline(1, _line(-9.0), 0.1)]], gt)
    assert clean["ap"]["divider"] == extra["ap"]["divider"] == {"0.5": 1.0, "1": 1.0, "1.5": 1.0}
    # ranked first, the same false positive costs: precision 0, 1/2, 2/3 -> monotone 2/3 over the recall
    first = _ap([[Polyline(1, _line(), 0.5), Polyline(1, _line(6.0), 0.4), Polyline(1, _line(-9.0), 0.9)]], gt)
    assert first["ap"]["divider"]["1"] == pytest.approx(2 / 3)


def test_reversing_a_polyline_changes_nothing_and_empty_inputs():
    gt = [[Polyline(3, np.array([[0, 0], [10, 0], [10, 10]]))]]
    forward = _ap([[Polyline(3, np.array([[0, 0.3], [10, 0.3], [10, 10]]), 0.7)]], gt)
    backward = _ap([[Polyline(3, np.array([[10, 10], [10, 0.3], [0, 0.3]]), 0.7)]], gt)
    assert forward["ap"] == backward["ap"]
    none = _ap([[]], gt)
    assert none["ap"]["boundary"] == {"0.5": 0.0, "1": 0.0, "1.5": 0.0} and none["map"] == 0.0
    empty_gt = _ap([[Polyline(3, _line(), 0.9)]], [[]])
    assert all(v is None for v in empty_gt["ap_class"].values()) and empty_gt["map"] is None
    assert json.loads(json.dumps(empty_gt)) == empty_gt  # no NaN: the record round-trips
    assert average_precision(np.zeros(0), np.zeros(0, bool), 0) != average_precision(np.zeros(0), np.zeros(0, bool), 0)


def test_matching_is_by_score_across_samples():
    # sample 1: a hit at 0.6; sample 2: a miss at 0.9 -> ranked miss, hit: precision 0, 1/2 at recall 0, 1/2
    got = _ap(
        [[Polyline(1, _line(), 0.6)], [Polyline(1, _line(9.0), 0.9)]],
        [[Polyline(1, _line())], [Polyline(1, _line(3.0))]],
        thresholds=(1.0,),
    )
    assert got["ap"]["divider"]["1"] == pytest.approx(0.5 * 0.5) and got["n_gt"]["divider"] == 2
