"""The 100 x 50 m range as one config layer: every model's map at 400 x 200 cells, the line width kept in
metres, IoU by distance band to 50 m."""

import pytest
import torch

from bimapper.bench.random_batch import random_batch
from bimapper.config import load_config
from bimapper.data.classes import get_class_set
from bimapper.metrics import BEVMetrics


def test_the_wide_layer_keeps_the_line_width_in_metres_and_adds_the_30_50_m_band():
    cfg = load_config(["synthetic-demo", "wide-range"])
    grid = cfg.grid.build()
    assert grid.shape == (200, 400) and grid.extent == (-50.0, 50.0, -25.0, 25.0)
    assert cfg.gt.line_width * grid.res[0] == pytest.approx(0.75)  # the paper's line width, as at 60 x 30 m
    m = BEVMetrics(get_class_set(cfg.data.classes), grid, chamfer=False)
    gt = torch.zeros(1, 4, 200, 400)
    gt[0, 0] = 1
    gt[0, 1, 100, 380:] = 1  # a divider only beyond 45 m ahead
    gt[0, 0, 100, 380:] = 0
    m.update(gt * 20 - 10, gt, None)
    out = m.compute()
    assert {"miou_0-10m", "miou_10-20m", "miou_20-30m", "miou_30-50m"} <= set(out)
    narrow = BEVMetrics(get_class_set(cfg.data.classes), load_config("synthetic-demo").grid.build(), chamfer=False)
    assert "miou_30-50m" not in narrow.compute()


@pytest.mark.parametrize("name", ["bimapper", "ipm_cb", "lss", "bevformer"])
def test_models_predict_the_whole_wide_grid(name):
    cfg = load_config(["synthetic-demo", f"models/{name}", "wide-range"])
    from bimapper.models import build_model

    with torch.no_grad():
        out = build_model(cfg).eval()(random_batch(cfg, 1))
    assert tuple(out["bev_logits"].shape) == (1, 4, 200, 400)
