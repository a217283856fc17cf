"""Fusion balance: GV vs LV feature magnitude at the fusion input, by hand and on a trained checkpoint."""

from __future__ import annotations

import json
import math

import pytest
import torch

from bimapper.cli import main
from bimapper.config import load_config
from bimapper.data.batch import collate
from bimapper.engine.balance import fusion_balance, spread_indices, stream_balance, stream_dropped
from bimapper.engine.data import make_dataset
from bimapper.engine.evaluate import evaluate
from bimapper.engine.predict import Predictor
from bimapper.errors import ConfigError
from bimapper.models import build_model


def _hand_made_output() -> dict[str, torch.Tensor]:
    """One sample, C = 2, 2 x 2 cells; the LV plane covers the top row only."""
    gv = torch.full((1, 2, 2, 2), 100.0)  # uncovered cells: large, must not count
    gv[0, :, 0, :] = torch.tensor([3.0, 4.0])[:, None]
    lv = torch.zeros(1, 2, 2, 2)
    lv[0, :, 0, 0] = torch.tensor([1.0, 0.0])
    lv[0, :, 0, 1] = torch.tensor([0.0, -2.0])
    return {"gv_bev": gv, "lv_bev": lv}


def test_stream_balance_against_hand_computed_numbers():
    r = stream_balance([_hand_made_output()], gv_weight=1.0, lv_weight=0.1)
    # covered GV values 3, 4, 3, 4; LV values 1, 0, 0, -2
    assert r["gv_rms"] == pytest.approx(math.sqrt(50 / 4))
    assert r["lv_rms"] == pytest.approx(math.sqrt(5 / 4))
    assert r["weighted_ratio"] == pytest.approx(10 * math.sqrt(10))
    assert r["cosine"] == pytest.approx((0.6 - 0.8) / 2)  # (3,4).(1,0)/5 and (3,4).(0,-2)/10
    assert r["cells"] == 2
    twice = stream_balance([_hand_made_output(), _hand_made_output()], 1.0, 1.0)
    assert twice["cells"] == 4 and twice["weighted_ratio"] == pytest.approx(math.sqrt(10))
    empty = {"gv_bev": torch.ones(1, 2, 2, 2), "lv_bev": torch.zeros(1, 2, 2, 2)}
    with pytest.raises(ConfigError, match="no BEV cell"):
        stream_balance([empty], 1.0, 0.1)


def test_samples_are_spread_over_the_split():
    assert spread_indices(80, 3) == [0, 40, 79]
    assert spread_indices(80, 1) == [0]
    assert spread_indices(5, 10) == spread_indices(5, None) == [0, 1, 2, 3, 4]
    assert len(spread_indices(80, 16)) == 16


def test_fusion_balance_cli_on_a_trained_checkpoint(trained_run, tmp_path, capsys):
    ckpt = trained_run / "checkpoints" / "last.ckpt"
    out = tmp_path / "balance.json"
    assert main(["fusion-balance", "--checkpoint", str(ckpt), "--out", str(out)]) == 0  # the whole split
    printed = capsys.readouterr().out
    assert printed.count(f"| {ckpt} | mlp | sum |") == 1
    (row,) = json.loads(out.read_text())
    predictor = Predictor.from_checkpoint(ckpt)
    fusion = predictor.cfg.model.fusion
    ds = make_dataset(predictor.cfg, "val")
    assert row["samples"] == len(ds) == 2
    direct = stream_balance([predictor.forward(collate([ds[0], ds[1]]))], fusion.gv_weight, fusion.lv_weight)
    assert (row["gv_weight"], row["lv_weight"]) == (fusion.gv_weight, fusion.lv_weight)
    for key in ("gv_rms", "lv_rms", "weighted_ratio", "cosine", "cells"):
        assert row[key] == pytest.approx(direct[key], rel=1e-5), key
    assert row["gv_rms"] > 0 and row["lv_rms"] > 0
    # the as-trained mIoU is the evaluation protocol's on the split
    assert row["miou"] == pytest.approx(evaluate(predictor, predictor.cfg, "val")["miou"], abs=1e-6)
    assert 0 <= row["miou_without_gv"] <= 1 and 0 <= row["miou_without_lv"] <= 1


def test_a_dropped_stream_is_its_fusion_weight_set_to_zero(trained_run):
    predictor = Predictor.from_checkpoint(trained_run / "checkpoints" / "last.ckpt")
    model, fusion = predictor.model, predictor.model.fusion
    batch = collate([make_dataset(predictor.cfg, "val")[0]])
    trained = predictor.forward(batch)["bev_logits"]
    for stream, weight in (("gv", "gv_weight"), ("lv", "lv_weight")):
        with stream_dropped(model, stream):
            dropped = predictor.forward(batch)
        assert float(dropped[f"{stream}_bev"].abs().max()) == 0.0
        saved = getattr(fusion, weight)
        setattr(fusion, weight, 0.0)
        try:
            zero_weight = predictor.forward(batch)["bev_logits"]
        finally:
            setattr(fusion, weight, saved)
        torch.testing.assert_close(dropped["bev_logits"], zero_weight, rtol=1e-5, atol=1e-5)
        assert not torch.allclose(dropped["bev_logits"], trained), stream
    torch.testing.assert_close(predictor.forward(batch)["bev_logits"], trained)  # the hook is gone


def test_fusion_balance_refuses_a_one_stream_model_and_bad_options(trained_run, tiny_overrides, capsys):
    ckpt = trained_run / "checkpoints" / "last.ckpt"
    assert main(["fusion-balance", "--checkpoint", str(ckpt), "--samples", "-1"]) == 2
    assert "--samples" in capsys.readouterr().err
    rig = Predictor.from_checkpoint(ckpt).rig
    cfg = load_config("tiny-cpu", tiny_overrides + ["model.name=gv_only", "model.aml.mode=off"])
    with pytest.raises(ConfigError, match="'gv_only' has no two streams"):
        fusion_balance(Predictor(build_model(cfg, rig), cfg, rig))
