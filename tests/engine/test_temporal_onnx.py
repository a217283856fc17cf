"""The streaming ONNX export (state in, state out, pose as input) against PyTorch over a 10-frame clip."""

import numpy as np
import pytest
import torch

from bimapper.config import load_config
from bimapper.data.batch import collate
from bimapper.engine.data import make_dataset
from bimapper.engine.predict import Predictor
from bimapper.geometry.bev_warp import flat_relative_pose
from bimapper.models import build_model
from bimapper.rigs import load_rig


@pytest.mark.slow
def test_streaming_onnx_equals_pytorch_over_a_10_frame_clip(tmp_path):
    pytest.importorskip("onnxruntime", reason="the deploy extra (make install-dev installs it)")
    from bimapper.deploy.onnx_export import OnnxPredictor, export_predictor

    cfg = load_config(
        "tiny-cpu",
        [
            "data.synthetic.scenes={train: 1, val: 1, test: 1}",
            "data.synthetic.towns={train: 1, val: 1, test: 1}",
            "data.synthetic.frames=10",
            "gt.line_width=2",
            "model.temporal.enabled=true",
        ],
    )
    torch.manual_seed(0)
    predictor = Predictor(build_model(cfg), cfg, load_rig(cfg.data.rig), "fp32")
    runtime = OnnxPredictor(export_predictor(predictor, tmp_path / "stream.onnx"))
    assert runtime.meta["temporal"] and runtime.meta["state_shape"] == [32, 40, 80]
    ds = make_dataset(cfg, "val")
    memory, state, prev_pose, gaps = None, np.zeros((1, 32, 40, 80), np.float32), None, []
    for f in range(10):
        batch = collate([ds[f]])
        ref = predictor.forward(batch, memory)
        memory = ref["memory"]
        pose = batch["ego_pose"]
        rel = torch.eye(3, dtype=torch.float64)[None] if prev_pose is None else flat_relative_pose(prev_pose, pose)
        logits, state = runtime.step(
            batch["images"].numpy(),
            batch["intrinsics"].numpy(),
            batch["ego_T_cam"].numpy(),
            state,
            rel.numpy(),
            np.array([1.0 if prev_pose is None else 0.0], np.float32),
        )
        prev_pose = pose
        gaps.append(float(np.abs(logits - ref["bev_logits"].numpy()).max()))
        assert np.allclose(state, memory["state"].numpy(), atol=1e-4)
    assert max(gaps) <= 1e-4, gaps
    single = OnnxPredictor.__new__(OnnxPredictor)  # a single-frame export's metadata (no second export)
    single.meta = {k: v for k, v in runtime.meta.items() if k not in ("temporal", "stream_inputs", "state_shape")}
    with pytest.raises(Exception, match="no memory"):
        single.step(*([None] * 6))
    with pytest.raises(Exception, match="this export streams"):
        runtime.logits(*([None] * 3))


@pytest.mark.slow
def test_bench_latency_times_the_streaming_export_and_checks_it_against_pytorchs_step(tmp_path, capsys):
    pytest.importorskip("onnxruntime", reason="the deploy extra (make install-dev installs it)")
    import json

    from bimapper.cli import main

    args = ["bench", "latency", "--config", "tiny-cpu", "--set", "model.temporal.enabled=true"]
    out = tmp_path / "lat.json"
    assert (
        main([*args, "--backends", "eager,memory,onnxruntime", "--repeats", "2", "--warmup", "0", "--json", str(out)])
        == 0
    )
    f = json.loads(out.read_text())
    assert f["model_temporal"] and set(f["median_s"]) == {"eager", "memory", "onnxruntime"} and not f["not_run"]
    assert f["max_abs_diff_vs_streaming_step"]["onnxruntime"] < 1e-4  # the export's step is PyTorch's step
    assert "onnxruntime" not in f["max_abs_diff_vs_eager"]  # the single-frame twin is another model
    assert "vs step" in capsys.readouterr().out
