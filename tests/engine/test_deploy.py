"""Deployment on a trained checkpoint: other cameras through a slot map, the robustness benchmark end to
end, and the ONNX export against PyTorch for two calibrations."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from bimapper.cli import main
from bimapper.config import load_config
from bimapper.engine.data import make_dataset
from bimapper.engine.predict import Predictor
from bimapper.errors import ConfigError
from bimapper.rigs import Camera, Rig
from bimapper.robustness import HELD_OUT_RIGS, apply_variant, nearest_yaw_slots


@pytest.fixture(scope="module")
def ckpt(trained_run):
    return trained_run / "checkpoints" / "last.ckpt"


@pytest.fixture(scope="module")
def predictor(ckpt):
    return Predictor.from_checkpoint(ckpt)


@pytest.fixture(scope="module")
def val_sample(tiny_overrides):
    return make_dataset(load_config("tiny-cpu", tiny_overrides), "val")[0]


def _four_camera_rig(sample) -> tuple[Rig, list[np.ndarray]]:
    """Cameras front, left, right, back of the sample as a 4-camera vehicle (other names, other order)."""
    names = {"front": 1, "left": 0, "right": 2, "back": 4}
    h, w = sample["images"].shape[-2:]
    cams = tuple(
        Camera(n, sample["intrinsics"][i].double().numpy(), sample["ego_T_cam"][i].double().numpy())
        for n, i in names.items()
    )
    images = [sample["images"][i].permute(1, 2, 0).numpy().copy() for i in names.values()]
    return Rig("four", (h, w), cams), images


def test_other_cameras_through_a_slot_map_equal_the_repeated_images(predictor, val_sample):
    rig, images = _four_camera_rig(val_sample)
    slots = nearest_yaw_slots(predictor.rig, rig)  # left and right repeated, as the paper fed its robot
    from bimapper.deploy import parse_slot_map

    with pytest.raises(ConfigError, match="--slots"):
        predictor.predict(images, rig)
    mapped = predictor.predict(images, rig, parse_slot_map(slots))
    # the same six slots built by hand: each slot gets its source camera's image and calibration
    src = [0, 1, 2, 0, 4, 2]
    by_hand = {
        "images": val_sample["images"][src][None],
        "intrinsics": val_sample["intrinsics"][src][None],
        "ego_T_cam": val_sample["ego_T_cam"][src][None],
    }
    logits = predictor.forward(by_hand)["bev_logits"][0]
    np.testing.assert_allclose(mapped.probs, logits.softmax(0).numpy(), atol=1e-5)


def test_predict_cli_takes_a_slot_map(ckpt, val_sample, tmp_path, capsys):
    import cv2

    rig, images = _four_camera_rig(val_sample)
    (tmp_path / "four.json").write_text(json.dumps(rig.to_dict()))
    paths = []
    for cam, img in zip(rig.cameras, images, strict=True):
        paths.append(str(tmp_path / f"{cam.name}.png"))
        cv2.imwrite(paths[-1], cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    slots = ",".join(
        f"CAM_{s}={c}"
        for s, c in [("FRONT_LEFT", "left"), ("FRONT", "front"), ("FRONT_RIGHT", "right"), ("BACK_LEFT", "left")]
        + [("BACK", "back"), ("BACK_RIGHT", "right")]
    )
    args = ["predict", "--checkpoint", str(ckpt), "--images", *paths, "--calib", str(tmp_path / "four.json")]
    assert main([*args, "--out", str(tmp_path / "no")]) == 2
    assert "--slots" in capsys.readouterr().err and not (tmp_path / "no").exists()
    assert main([*args, "--slots", slots, "--out", str(tmp_path / "pred")]) == 0
    assert np.load(tmp_path / "pred" / "bev_index.npy").shape == (80, 160)
    assert main([*args, "--slots", "CAM_FRONT=front", "--out", str(tmp_path / "bad")]) == 2
    assert "CAM_FRONT_LEFT" in capsys.readouterr().err


def test_robustness_benchmark_writes_every_suite(ckpt, predictor, tiny_overrides, tmp_path, capsys):
    from bimapper.robustness import score

    out = tmp_path / "rob"
    assert main(["robustness", "--checkpoint", str(ckpt), "--out", str(out), "--limit", "2"]) == 0
    record = json.loads((out / "robustness.json").read_text())
    assert [r["rig"] for r in record["rigs"]] == [v.name for v in HELD_OUT_RIGS] + ["robot-4cam"]
    assert len(record["calibration"]) == 4 * 3 * 2 and len(record["corruptions"]) == 8 * 3
    assert all(r["samples"] == 2 for r in record["rigs"] + record["calibration"] + record["corruptions"])
    nominal = record["nominal"]["miou"]
    assert all(r["drop"] == pytest.approx(r["miou"] - nominal) for r in record["corruptions"])
    assert (out / "robustness.md").read_text().count("| camera_crash |") == 1
    assert (out / "robustness.png").stat().st_size > 10_000
    assert (out / "rigs" / "robot-4cam.json").is_file()
    # the nominal row is the evaluation protocol's mIoU of the same samples
    from bimapper.engine.evaluate import evaluate

    cfg = predictor.cfg
    assert nominal == pytest.approx(evaluate(predictor, cfg, "val", limit=2)["miou"], abs=1e-6)
    ds = make_dataset(cfg, "val")
    assert score(predictor, [ds[0], ds[1]], cfg)["miou"] == pytest.approx(nominal)


def test_robustness_refuses_bad_options(ckpt, tmp_path, capsys):
    assert main(["robustness", "--checkpoint", str(ckpt), "--out", str(tmp_path / "x"), "--limit", "-1"]) == 2
    assert "--limit" in capsys.readouterr().err
    assert main(["robustness", "--checkpoint", str(tmp_path / "none.ckpt"), "--out", str(tmp_path / "y")]) == 2
    assert "none.ckpt" in capsys.readouterr().err


def test_onnx_export_matches_pytorch_for_two_calibrations(trained_onnx, predictor, val_sample):
    from bimapper.deploy.onnx_export import OnnxPredictor

    runtime = OnnxPredictor(trained_onnx)  # exported by the CLI's export-onnx (tests/engine/conftest.py)
    assert runtime.meta["camera_slots"] == list(predictor.rig.camera_names)
    other = apply_variant(predictor.rig, HELD_OUT_RIGS[-1]).resized(tuple(predictor.cfg.data.image_size_hw))
    calibrations = [
        (val_sample["intrinsics"], val_sample["ego_T_cam"]),
        (other.intrinsics(), other.ego_T_cam()),
    ]
    images = torch.stack([val_sample["images"], val_sample["images"].flip(-1)])  # batch of 2
    outputs, parity = [], []
    for k, e in calibrations:
        batch = {
            "images": images,
            "intrinsics": k.float().expand(2, -1, -1, -1),
            "ego_T_cam": e.float().expand(2, -1, -1, -1),
        }
        ref = predictor.forward(batch)["bev_logits"].numpy()
        got = runtime.logits(batch["images"].numpy(), batch["intrinsics"].numpy(), batch["ego_T_cam"].numpy())
        assert got.shape == ref.shape
        parity.append(np.abs(got - ref).max())
        assert parity[-1] <= 1e-4
        assert (got.argmax(1) == ref.argmax(1)).mean() >= 0.999
        outputs.append(got)
    # the calibration really is an input: the other rig changes the logits far beyond the parity error
    assert np.abs(outputs[0] - outputs[1]).max() > 20 * max(parity)
    single = runtime.logits(
        images[:1].numpy(),
        *(
            t[:1].numpy()
            for t in (
                calibrations[0][0].float().expand(2, -1, -1, -1),
                calibrations[0][1].float().expand(2, -1, -1, -1),
            )
        ),
    )
    np.testing.assert_allclose(single[0], outputs[0][0], atol=1e-4)  # the batch axis is dynamic
    # the map as polylines: numpy post-processing after onnxruntime = the PyTorch path's polylines
    from bimapper.vectors import vectorize

    k, e = calibrations[0]
    feed = (images.numpy(), k.float().expand(2, -1, -1, -1).numpy(), e.float().expand(2, -1, -1, -1).numpy())
    onnx_lines = runtime.vectors(*feed)
    ref_logits = predictor.forward(
        {"images": images, "intrinsics": torch.from_numpy(feed[1]), "ego_T_cam": torch.from_numpy(feed[2])}
    )["bev_logits"]
    for b in range(2):
        torch_lines = vectorize(torch.sigmoid(ref_logits[b]).numpy(), predictor.grid, predictor.classes)
        assert len(onnx_lines[b]) == len(torch_lines) > 0
        for a_line, t_line in zip(onnx_lines[b], torch_lines, strict=True):
            assert a_line.cls == t_line.cls and np.allclose(a_line.points, t_line.points)
            assert a_line.score == pytest.approx(t_line.score, abs=1e-4)


def test_bench_latency_times_eager_and_onnxruntime_side_by_side(ckpt, trained_onnx, tmp_path, capsys):
    out = tmp_path / "latency.json"
    args = ["bench", "latency", "--checkpoint", str(ckpt), "--backends", "eager,onnxruntime", "--repeats", "2"]
    args += ["--onnx", str(trained_onnx)]  # that checkpoint's export, made once for the ONNX tests
    assert main([*args, "--warmup", "0", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "onnxruntime" in text and "vs eager" in text
    f = json.loads(out.read_text())
    assert set(f["median_s"]) == {"eager", "onnxruntime"} and all(v > 0 for v in f["median_s"].values())
    assert f["max_abs_diff_vs_eager"]["onnxruntime"] <= 1e-4 and f["not_run"] == {}
    assert main(["bench", "latency", "--checkpoint", str(ckpt), "--backends", "tensorrt"]) == 2
    assert "tensorrt" in capsys.readouterr().err


@pytest.mark.parametrize("row", ["lss", "bevformer"])
def test_baselines_with_their_own_sampling_ops_export_to_onnx(row, tmp_path):
    """LSS (lift with K^-1, splat by index_add) and BEVFormer (deformable sampling) export and match
    PyTorch too (random weights; the other rows share the Bi-Mapper / IPM / MLP ops tested above)."""
    pytest.importorskip("onnxruntime", reason="the deploy extra (make install-dev installs it)")
    from bimapper.deploy.onnx_export import ExportModule, OnnxPredictor, example_inputs, export_predictor
    from bimapper.models import build_model
    from bimapper.rigs import load_rig

    cfg = load_config(["tiny-cpu", f"models/{row}"])
    rig = load_rig(cfg.data.rig)
    torch.manual_seed(0)
    predictor = Predictor(build_model(cfg, rig), cfg, rig, "fp32")
    runtime = OnnxPredictor(export_predictor(predictor, tmp_path / f"{row}.onnx"))
    images, k, e = example_inputs(predictor, 1)
    images = torch.randint(0, 256, images.shape, dtype=torch.uint8, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        ref = ExportModule(predictor.model).eval()(images, k, e).numpy()
    got = runtime.logits(images.numpy(), k.numpy(), e.numpy())
    assert np.abs(got - ref).max() <= 1e-4 and (got.argmax(1) == ref.argmax(1)).mean() >= 0.999
