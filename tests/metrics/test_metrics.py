import math

import numpy as np
import pytest
import torch

from bimapper.data.classes import get_class_set
from bimapper.geometry import BEVGrid
from bimapper.metrics import BEVMetrics, ChamferAccumulator, ConfusionAccumulator, IoUAccumulator, chamfer_sums


def _logits(index: np.ndarray, k: int = 4) -> torch.Tensor:
    """Logits whose argmax is ``index`` ``(B, Y, X)``."""
    return torch.nn.functional.one_hot(torch.as_tensor(index), k).permute(0, 3, 1, 2).float()


def _onehot(index: np.ndarray, k: int = 4) -> torch.Tensor:
    return torch.nn.functional.one_hot(torch.as_tensor(index), k).permute(0, 3, 1, 2)


def test_iou_by_hand_and_split_pooling():
    gt = np.zeros((2, 4, 4), int)
    pred = np.zeros((2, 4, 4), int)
    gt[0, 0, :2] = 1  # sample 0: 2 GT divider px, predicted 1 of them
    pred[0, 0, 0] = 1
    gt[1, :, :] = 1  # sample 1: 16 GT px, all predicted
    pred[1, :, :] = 1
    acc = IoUAccumulator(4, [1, 2, 3])
    acc.update(_logits(pred), _onehot(gt))
    out = acc.compute()
    assert math.isclose(out["iou"][1], 17 / 18, rel_tol=1e-6)  # pooled: (1 + 16) / (2 + 16)
    assert abs(out["iou"][1] - (0.5 + 1) / 2) > 0.1  # not the mean of per-sample IoUs
    assert out["iou"][2] == 0 and out["iou"][3] == 0  # absent classes: 0 / (0 + 1e-7)
    assert math.isclose(out["miou"], (17 / 18) / 3, rel_tol=1e-6)


def test_iou_honours_valid_and_bands():
    grid = BEVGrid((-30.0, 30.0, 7.5), (-7.5, 7.5, 7.5))  # 2 x 8 cells, column centres +-3.75 ... +-26.25
    gt = np.zeros((1, 2, 8), int)
    pred = np.zeros((1, 2, 8), int)
    gt[0, :, 4] = 1  # x = +3.75: band 0-10
    pred[0, :, 4] = 1
    gt[0, :, 7] = 1  # x = 26.25: band 20-30, missed
    valid = torch.ones(1, 2, 8, dtype=torch.bool)
    acc = IoUAccumulator(4, [1], grid.cell_centres()[0, :, 0])
    acc.update(_logits(pred), _onehot(gt), valid)
    out = acc.compute()
    assert math.isclose(out["iou"][1], 0.5, rel_tol=1e-6)
    assert math.isclose(out["miou_0-10m"], 1.0, rel_tol=1e-6) and out["miou_20-30m"] == 0.0
    valid[0, :, 7] = False  # the missed cells do not count any more
    acc = IoUAccumulator(4, [1])
    acc.update(_logits(pred), _onehot(gt), valid)
    assert math.isclose(acc.compute()["iou"][1], 1.0, rel_tol=1e-6)


def test_chamfer_by_hand_and_empty_sides():
    res = (0.5, 0.5)
    pred = np.zeros((5, 5), bool)
    gt = np.zeros((5, 5), bool)
    pred[0, 0] = True
    gt[0, 3] = True  # 3 px = 1.5 m apart
    assert chamfer_sums(pred, gt, res) == (1.5, 1, 1.5, 1)
    empty = np.zeros((5, 5), bool)
    assert chamfer_sums(pred, empty, res) == (5.0, 1, 0.0, 0)  # empty GT: 5 m per predicted pixel
    assert chamfer_sums(empty, gt, res) == (0.0, 0, 5.0, 1)  # empty prediction
    assert chamfer_sums(empty, empty, res) == (0.0, 0, 0.0, 0)
    far = np.zeros((40, 40), bool)
    far[39, 39] = True
    near = np.zeros((40, 40), bool)
    near[0, 0] = True
    assert math.isclose(chamfer_sums(near, far, res)[0], 39 * 2**0.5 * 0.5)  # summed unclipped (27.6 m)


def test_chamfer_sums_distances_unclipped_and_caps_only_the_pooled_mean():
    # HDMapNet: one predicted pixel at (100, 100), GT pixels at (100, 100) and (100, 160) on a 0.15 m
    # grid: GT -> pred distances 0 and 60 px = 9 m, CD_L = (0 + 9) / 2 = 4.5 m (a 5 m clip per point
    # would give 2.5 m); CD = (0 + 0 + 9) / 3 = 3 m
    pred = np.zeros((1, 200, 400), int)
    gt = np.zeros((1, 200, 400), int)
    pred[0, 100, 100] = 1
    gt[0, 100, 100] = gt[0, 100, 160] = 1
    acc = ChamferAccumulator(4, [1], (0.15, 0.15))
    acc.update(_logits(pred), _onehot(gt))
    out = acc.compute()
    assert math.isclose(out["cd_gt"][1], 4.5) and out["cd_pred"][1] == 0.0 and math.isclose(out["cd"][1], 3.0)
    # a pooled mean above 5 m is capped at 5 m
    far = np.zeros((1, 200, 400), int)
    far[0, 100, 399] = 1  # 299 px = 44.85 m from the prediction
    acc = ChamferAccumulator(4, [1], (0.15, 0.15))
    acc.update(_logits(pred), _onehot(far))
    assert acc.compute()["cd_gt"][1] == 5.0 and acc.compute()["cd"][1] == 5.0


def test_chamfer_equals_brute_force_on_random_masks():
    rng = np.random.default_rng(0)
    res_yx = (0.15, 0.2)
    for _ in range(5):
        pred, gt = rng.random((30, 40)) < 0.05, rng.random((30, 40)) < 0.05
        p = np.argwhere(pred) * res_yx
        g = np.argwhere(gt) * res_yx
        d = np.sqrt(((p[:, None] - g[None]) ** 2).sum(-1))
        sp, npred, sl, ngt = chamfer_sums(pred, gt, res_yx)
        assert npred == len(p) and ngt == len(g)
        assert abs(sp - d.min(1).sum()) < 1e-6
        assert abs(sl - d.min(0).sum()) < 1e-6


def test_chamfer_pooling_over_the_split():
    acc = ChamferAccumulator(4, [1], (1.0, 1.0))
    gt = np.zeros((2, 5, 5), int)
    pred = np.zeros((2, 5, 5), int)
    pred[0, 0, 0], gt[0, 0, 2] = 1, 1  # 2 m both ways
    pred[1, 1, 1], pred[1, 1, 2], gt[1, 1, 1], gt[1, 1, 2] = 1, 1, 1, 1  # perfect, 2 px each
    acc.update(_logits(pred), _onehot(gt))
    out = acc.compute()
    assert math.isclose(out["cd_pred"][1], 2 / 3) and math.isclose(out["cd_gt"][1], 2 / 3)
    assert math.isclose(out["cd"][1], 4 / 6)  # pooled, not the mean of per-sample means (1.0)


def test_confusion_iou_for_cam2bev():
    gt = np.array([[[0, 0, 1, 2]]])
    pred = np.array([[[0, 1, 1, 2]]])
    acc = ConfusionAccumulator(3)
    acc.update(_logits(pred, 3), _onehot(gt, 3))
    out = acc.compute()
    assert np.allclose(out["iou"], [0.5, 0.5, 1.0]) and math.isclose(out["miou"], 2 / 3)


def test_gt_as_pred_gives_iou_one_and_cd_zero():
    grid = BEVGrid.nuscenes()
    gt = np.zeros((1, 200, 400), int)
    gt[0, 97:104, :] = 1
    gt[0, 10:20, 50:60] = 3
    m = BEVMetrics(get_class_set("nuscenes-map"), grid)
    m.update(_logits(gt), _onehot(gt))
    out = m.compute()
    assert out["iou"][1] == pytest.approx(1.0) and out["iou"][3] == pytest.approx(1.0)
    assert out["cd"][1] == 0.0 and out["cd"][3] == 0.0 and out["samples"] == 1
