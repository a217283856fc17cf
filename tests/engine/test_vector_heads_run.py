"""HDMapNet's vector heads end to end: a tiny training with their losses, eval reporting the heads'
AP (and HDMapNet's), predict writing their polylines, and the ONNX path giving the same polylines."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from bimapper.cli import main
from bimapper.config import load_config
from bimapper.data.batch import collate
from bimapper.engine.data import make_dataset
from bimapper.engine.predict import Predictor
from bimapper.vectors import HEAD_KEYS, predicted_polylines


@pytest.fixture(scope="module")
def heads_run(tmp_path_factory, tiny_overrides):
    from bimapper.engine import train

    run = tmp_path_factory.mktemp("heads-run")
    cfg = load_config("tiny-cpu", [*tiny_overrides, "model.vector.enabled=true", "gt.cache=null", "train.epochs=1"])
    train(cfg, run, enable_progress_bar=False)
    return cfg, run / "checkpoints" / "last.ckpt"


def test_heads_train_and_eval_reports_their_ap_and_hdmapnet_s(heads_run, tmp_path):
    cfg, ckpt = heads_run
    rows = (ckpt.parent.parent / "csv" / "metrics.csv").read_text().splitlines()
    header = rows[0].split(",")
    for term in ("direction", "embed_var", "embed_dist", "embed_reg"):
        assert any(term in h for h in header), header  # the heads' losses are trained and logged
    out = tmp_path / "eval"
    assert main(["eval", "--checkpoint", str(ckpt), "--split", "val", "--out", str(out)]) == 0
    v = json.loads((out / "metrics.json").read_text())["vector"]
    assert v["source"] == "heads" and v["hdmapnet"]["definition"] == "hdmapnet"
    assert v["hdmapnet"]["thresholds"] == [0.2, 0.5, 1.0] and v["thresholds"] == [0.5, 1.0, 1.5]
    assert set(v["vectoriser"]["ap"]) == set(v["ap"])  # the same logits through the vectoriser, beside
    seq = tmp_path / "seq"
    assert main(["predict", "--checkpoint", str(ckpt), "--scene", "0", "--split", "val", "--out", str(seq)]) == 0
    geo = json.loads((seq / "frame_000" / "vectors.geojson").read_text())
    assert geo["type"] == "FeatureCollection"


def test_onnx_export_carries_the_heads_and_gives_the_pytorch_polylines(heads_run, tmp_path):
    pytest.importorskip("onnxruntime", reason="the deploy extra (make install-dev installs it)")
    from bimapper.deploy.onnx_export import OnnxPredictor, export_predictor

    cfg, ckpt = heads_run
    predictor = Predictor.from_checkpoint(ckpt)
    with torch.no_grad():  # a divider everywhere the model half-sees one: polylines to compare for sure
        predictor.model.decoder.head.bias[1] += 3.0
    path = export_predictor(predictor, tmp_path / "heads.onnx")
    runtime = OnnxPredictor(path)
    assert runtime.meta["outputs"] == ["bev_logits", *HEAD_KEYS]
    batch = collate([make_dataset(cfg, "val")[i] for i in range(2)])
    feed = (batch["images"].numpy(), batch["intrinsics"].float().numpy(), batch["ego_T_cam"].float().numpy())
    got = runtime.outputs(*feed)
    ref = predictor.forward(
        {"images": batch["images"], "intrinsics": batch["intrinsics"].float(), "ego_T_cam": batch["ego_T_cam"].float()}
    )
    for k in ("bev_logits", *HEAD_KEYS):
        assert np.abs(got[k] - ref[k].numpy()).max() <= 1e-4, k
    onnx_lines = runtime.vectors(*feed)
    total = 0
    for b in range(2):
        heads = {k: ref[k][b].numpy() for k in HEAD_KEYS}
        probs = torch.sigmoid(ref["bev_logits"][b]).numpy()
        torch_lines = predicted_polylines(probs, predictor.grid, predictor.classes, heads, predictor.cfg.model.vector)
        assert len(onnx_lines[b]) == len(torch_lines)
        for a_line, t_line in zip(onnx_lines[b], torch_lines, strict=True):
            assert a_line.cls == t_line.cls and np.allclose(a_line.points, t_line.points)
            assert a_line.score == pytest.approx(t_line.score, abs=1e-4)
        total += len(torch_lines)
    assert total > 0
