import math

import pytest
import torch

from bimapper.config import AMLConfig, load_config
from bimapper.errors import ConfigError
from bimapper.losses import aml_losses, aml_schedule, asl_loss, bev_bce, bev_pos_weights, mutual_loss


def test_aml_schedule_is_a_pure_function_of_epoch():
    assert [aml_schedule(e, "asynchronous", 5) for e in (0, 4, 5, 29)] == [
        (1.0, 0.0),
        (1.0, 0.0),
        (1.0, 1.0),
        (1.0, 1.0),
    ]
    assert aml_schedule(0, "synchronous", 5) == (1.0, 1.0)
    assert aml_schedule(9, "lv_teacher", 5) == (1.0, 0.0)
    assert aml_schedule(0, "gv_teacher", 5) == (0.0, 1.0)
    assert aml_schedule(9, "off", 5) == (0.0, 0.0)


def test_mutual_losses_by_hand():
    student = torch.tensor([0.0, math.log(3.0)]).view(1, 2, 1, 1)  # softmax (0.25, 0.75)
    teacher = torch.tensor([0.4, 0.6]).view(1, 2, 1, 1)
    assert math.isclose(mutual_loss(student, teacher, "ce").item(), -math.log(0.75), rel_tol=1e-6)  # hard mask = 1
    kl = 0.4 * math.log(0.4 / 0.25) + 0.6 * math.log(0.6 / 0.75)
    assert math.isclose(mutual_loss(student, teacher, "kl").item(), kl, rel_tol=1e-5)
    assert math.isclose(mutual_loss(student, teacher, "l2").item(), (0.15**2 + 0.15**2) / 2, rel_tol=1e-5)

    def bce(x, y):
        return -(y * math.log(1 / (1 + math.exp(-x))) + (1 - y) * math.log(1 - 1 / (1 + math.exp(-x))))

    # the released code: BCE-with-logits on the softmax outputs against the teacher's hard p > 0.5 mask
    ref = (bce(0.25, 0.0) + bce(0.75, 1.0)) / 2
    assert math.isclose(mutual_loss(student, teacher, "reference").item(), ref, rel_tol=1e-5)
    assert mutual_loss(teacher.log(), teacher, "kl").abs() < 1e-6


def test_teacher_is_detached():
    gv = torch.randn(1, 2, 3, 3, requires_grad=True)
    lv = torch.randn(1, 2, 3, 3, requires_grad=True)
    losses = aml_losses({"aml_gv_logits": gv, "aml_lv_logits": lv}, epoch=0, cfg=AMLConfig())
    assert set(losses) == {"aml_lv_to_gv"}
    losses["aml_lv_to_gv"].backward()
    assert gv.grad is not None and lv.grad is None


def test_asl_teacher_from_merged_probability():
    gv = torch.zeros(1, 2, 1, 2, requires_grad=True)
    p = torch.tensor([0.9, 0.1]).view(1, 1, 1, 2)
    losses = aml_losses({"aml_gv_logits": gv, "aml_lv_logits": gv, "lv_asl_fg_prob": p}, 0, AMLConfig(lv_teacher="asl"))
    assert math.isclose(losses["aml_lv_to_gv"].item(), math.log(2), rel_tol=1e-6)  # uniform student vs hard mask


def test_bev_bce_honours_valid_and_pos_weight():
    logits = torch.zeros(1, 2, 1, 2)
    gt = torch.tensor([[1.0, 0.0], [0.0, 1.0]]).view(1, 2, 1, 2)
    valid = torch.tensor([[[True, False]]])
    # valid cell: channel 0 positive (2.13 * log 2), channel 1 negative (log 2)
    assert math.isclose(bev_bce(logits, gt, valid, 2.13).item(), (2.13 + 1) * math.log(2) / 2, rel_tol=1e-6)
    assert math.isclose(bev_bce(logits, gt, None, 1.0).item(), math.log(2), rel_tol=1e-6)


def test_per_class_pos_weight():
    cfg = load_config(None, ["loss.bev_class_pos_weight={ped_crossing: 6.0}"])
    assert bev_pos_weights(cfg) == [2.13, 2.13, 6.0, 2.13]
    logits, gt = torch.zeros(1, 4, 1, 1), torch.tensor([0.0, 0.0, 1.0, 0.0]).view(1, 4, 1, 1)
    # one cell: ped_crossing positive (6 log 2), three negatives (log 2 each), mean over 4 channels
    assert math.isclose(bev_bce(logits, gt, None, bev_pos_weights(cfg)).item(), 9 * math.log(2) / 4, rel_tol=1e-6)
    with pytest.raises(ConfigError, match=r"unknown class\(es\) \['crosswalk'\]"):
        bev_pos_weights(load_config(None, ["loss.bev_class_pos_weight={crosswalk: 6.0}"]))


def test_asl_sums_cameras_and_means_cells():
    logits = torch.zeros(1, 2, 4, 1, 3)  # uniform over 4 classes: CE = log 4 per cell
    gt = torch.full((1, 2, 4, 1, 3), 0.25)
    valid = torch.ones(1, 2, 1, 3, dtype=torch.bool)
    valid[0, 1, 0, :2] = False
    assert math.isclose(asl_loss(logits, gt, valid).item(), 2 * math.log(4), rel_tol=1e-6)
    with pytest.raises(ValueError, match="asl_type"):
        asl_loss(logits, gt, valid, "focal")


def test_asl_bce_is_the_released_form_pos_weight_and_one_mean():
    # BCE-with-logits at logit 0 costs log 2 per negative and pos_weight * log 2 per positive; the
    # released form takes one mean over every valid cell, channel and camera (not per camera, summed)
    logits = torch.zeros(1, 2, 2, 1, 2)
    gt = torch.zeros(1, 2, 2, 1, 2)
    gt[:, :, 1] = 1.0  # channel 1 positive everywhere
    valid = torch.ones(1, 2, 1, 2, dtype=torch.bool)
    valid[0, 1, 0, 1] = False
    expected = (2.13 + 1) * math.log(2) / 2
    assert math.isclose(asl_loss(logits, gt, valid, "bce", 2.13).item(), expected, rel_tol=1e-6)
    assert math.isclose(asl_loss(logits, gt, None, "bce", 1.0).item(), math.log(2), rel_tol=1e-6)
