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


def test_the_map_coverage_per_band_is_the_share_of_ground_truth_cells_and_the_command_prints_it(capsys):
    import numpy as np

    from bimapper.cli import main
    from bimapper.engine.data import make_dataset
    from bimapper.errors import ConfigError
    from bimapper.gt.coverage import band_coverage

    sets = ["data.synthetic.cache=null", "gt.cache=null", "data.synthetic.frames=3", "data.synthetic.scenes.val=2"]
    cfg = load_config(["tiny-cpu", "wide-range"], sets)
    rows = band_coverage(cfg, "val", every=2)
    assert [r.band_m for r in rows] == [(0.0, 10.0), (10.0, 20.0), (20.0, 30.0), (30.0, 50.0)]
    ds = make_dataset(cfg, "val")
    x = np.abs(cfg.grid.build().axis_centres()[0])
    marked = [ds[i]["bev_gt"][1:].numpy().any(0) for i in range(0, len(ds), 2)]  # (Y, X) of samples 0, 2, 4
    assert len(marked) == 3
    for r in rows:
        cols = (x >= r.band_m[0]) & (x < r.band_m[1])
        assert r.cell_share == pytest.approx(np.mean([m[:, cols].mean() for m in marked]))
        assert r.sample_share == pytest.approx(np.mean([m[:, cols].any() for m in marked]))
    assert 0 < rows[-1].cell_share < 1
    args = ["prepare-gt", "--config", "tiny-cpu", "--config", "wide-range", *(a for s in sets for a in ("--set", s))]
    assert main([*args, "--split", "val", "--coverage", "2"]) == 0
    assert f"| 30-50 m | {100 * rows[-1].cell_share:.1f}% |" in capsys.readouterr().out
    with pytest.raises(ConfigError, match="brings its own labels"):
        band_coverage(load_config("cam2bev-tiny"), "val")
