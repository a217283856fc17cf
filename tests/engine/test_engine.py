"""End to end through the CLI on a tiny synthetic set: train -> checkpoint -> eval -> predict -> viz,
resume, 2-process DDP, and an overfit test of model + losses + ground truth."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from bimapper.cli import main
from bimapper.config import load_config
from bimapper.data.batch import collate
from bimapper.engine import make_dataset, train
from bimapper.engine.module import CHECKPOINT_KEY
from bimapper.errors import ConfigError
from tests.engine.drive_files import write_drive


def _csv(run):
    return list(csv.DictReader(open(run / "csv" / "metrics.csv")))


def test_train_writes_checkpoints_logs_and_config(trained_run):
    names = sorted(p.name for p in (trained_run / "checkpoints").iterdir())
    assert names == ["epoch000.ckpt", "epoch001.ckpt", "last.ckpt"]  # train.keep_checkpoints: all
    assert (trained_run / "config.yaml").is_file() and (trained_run / "tensorboard").is_dir()
    ckpt = torch.load(trained_run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
    payload = ckpt[CHECKPOINT_KEY]
    assert payload["classes"] == ["background", "divider", "ped_crossing", "boundary"]
    assert payload["grid"]["xbound"] == [-30.0, 30.0, 0.375] and len(payload["rig"]["cameras"]) == 6
    assert payload["config"]["model"]["aml"]["start_epoch"] == 1 and ckpt["epoch"] == 1
    rows = _csv(trained_run)
    # the AML schedule: GV teaches LV only from epoch 1
    assert not any(r.get("train/aml_gv_to_lv_epoch") for r in rows if r["epoch"] == "0")
    assert any(r.get("train/aml_gv_to_lv_epoch") for r in rows if r["epoch"] == "1")
    assert any(r.get("val/miou") for r in rows) and any(r.get("val/asl_miou") for r in rows)


@pytest.mark.parametrize(("keep", "names"), [("last", ["last.ckpt"]), ("best", ["best.ckpt", "last.ckpt"])])
def test_last_checkpoint_is_written_after_every_epoch(tiny_overrides, tmp_path, keep, names):
    """A run killed after epoch 0 has its last.ckpt (every mode); best.ckpt is the epoch of the best val mIoU;
    train.threads is the thread count of the training only."""
    import lightning as L

    before = torch.get_num_threads()
    threads = 2 if before == 1 else 1

    class Probe(L.Callback):
        seen = None
        threads_seen = None

        def on_train_epoch_start(self, trainer, module):
            self.threads_seen = torch.get_num_threads()
            if trainer.current_epoch == 1:
                path = tmp_path / "checkpoints" / "last.ckpt"
                self.seen = torch.load(path, map_location="cpu", weights_only=True)["epoch"] if path.is_file() else None

    probe = Probe()
    cfg = load_config("tiny-cpu", tiny_overrides + [f"train.keep_checkpoints={keep}", f"train.threads={threads}"])
    train(cfg, tmp_path, enable_progress_bar=False, callbacks=[probe])
    assert probe.seen == 0
    # train.threads holds while training and no longer: a library caller keeps its own setting
    assert probe.threads_seen == threads and torch.get_num_threads() == before
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == names
    if keep == "best":
        miou = [float(r["val/miou"]) for r in _csv(tmp_path) if r.get("val/miou")]
        best = torch.load(tmp_path / "checkpoints" / "best.ckpt", map_location="cpu", weights_only=True)
        assert best["epoch"] == int(np.argmax(miou))


def test_eval_writes_metrics(trained_run, tmp_path, capsys):
    out = tmp_path / "eval"
    assert main(["eval", "--checkpoint", str(trained_run / "checkpoints" / "last.ckpt"), "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["samples"] == 2 and m["split"] == "val" and len(m["iou"]) == 4 and len(m["cd"]) == 4
    assert m["line_width_m"] == 2 * 0.375
    assert "divider IoU | CD_p | CD_L | CD" in (out / "metrics.md").read_text()


def test_eval_in_bf16_matches_fp32_and_names_its_device(trained_run, tmp_path, capsys):
    """bf16 autocast (what `eval --device cuda` runs) against fp32, here on the CPU: the class maps agree
    on >= 99.5% of the cells and mIoU within 0.01 (docs/training.md states the tolerance)."""
    from bimapper.engine import Predictor, make_dataset
    from bimapper.engine.evaluate import evaluate_checkpoint

    ckpt = trained_run / "checkpoints" / "last.ckpt"
    fp32 = evaluate_checkpoint(ckpt, precision="fp32")
    bf16 = evaluate_checkpoint(ckpt, precision="bf16")
    assert fp32["precision"] == "fp32" and bf16["precision"] == "bf16" and fp32["device"] == "cpu"
    assert abs(fp32["miou"] - bf16["miou"]) <= 0.01
    a, b = Predictor.from_checkpoint(ckpt, precision="fp32"), Predictor.from_checkpoint(ckpt, precision="bf16")
    batch = collate([make_dataset(a.cfg, "val")[i] for i in range(2)])
    agree = (a.forward(batch)["bev_logits"].argmax(1) == b.forward(batch)["bev_logits"].argmax(1)).float().mean()
    assert agree >= 0.995, agree
    if not torch.cuda.is_available():
        capsys.readouterr()
        assert main(["eval", "--checkpoint", str(ckpt), "--device", "cuda", "--out", str(tmp_path / "e")]) != 0
        assert "--device: 'cuda' asked for, but this torch sees no CUDA GPU" in capsys.readouterr().err


def test_eval_gt_as_pred_is_perfect(trained_run, tiny_overrides, tmp_path, capsys):
    sets = sum([["--set", o] for o in tiny_overrides], [])
    assert main(["eval", "--gt-as-pred", "--config", "tiny-cpu", *sets, "--out", str(tmp_path)]) == 0
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert abs(m["miou"] - 1.0) < 1e-6 and max(m["cd"]) == 0.0


def _write_user_inputs(tiny_overrides, folder):
    cfg = load_config("tiny-cpu", tiny_overrides)
    sample = make_dataset(cfg, "val")[0]
    paths = []
    for name, img in zip(sample["meta"]["camera_names"], sample["images"], strict=True):
        path = folder / f"{name}.png"
        cv2.imwrite(str(path), cv2.cvtColor(img.permute(1, 2, 0).numpy(), cv2.COLOR_RGB2BGR))
        paths.append(str(path))
    calib = {
        "name": "my-car",
        "image_size_hw": list(cfg.data.image_size_hw),
        "cameras": [
            {"name": n, "intrinsics": k.tolist(), "translation": e[:3, 3].tolist(), "ego_R_cam": e[:3, :3].tolist()}
            for n, k, e in zip(
                sample["meta"]["camera_names"], sample["intrinsics"].double(), sample["ego_T_cam"].double(), strict=True
            )
        ],
    }
    (folder / "calib.json").write_text(json.dumps(calib))
    return paths, calib


def test_predict_on_user_images_and_calibration(trained_run, tiny_overrides, tmp_path, capsys):
    paths, calib = _write_user_inputs(tiny_overrides, tmp_path)
    ckpt = str(trained_run / "checkpoints" / "last.ckpt")
    out = tmp_path / "pred"
    assert (
        main(
            [
                "predict",
                "--checkpoint",
                ckpt,
                "--images",
                *paths,
                "--calib",
                str(tmp_path / "calib.json"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert np.load(out / "bev_index.npy").shape == (80, 160)
    assert np.load(out / "bev_probs.npy").shape == (4, 80, 160)
    assert cv2.imread(str(out / "bev.png")).shape == (80, 160, 3)
    geo = json.loads((out / "vectors.geojson").read_text())  # the map as polylines, ego-frame metres
    assert geo["type"] == "FeatureCollection" and geo["frame"].startswith("ego")
    for f in geo["features"]:
        assert f["geometry"]["type"] == "LineString" and len(f["geometry"]["coordinates"]) >= 2
        assert (
            f["properties"]["class"] in ("divider", "ped_crossing", "boundary") and 0 <= f["properties"]["score"] <= 1
        )
        assert all(-30 <= x <= 30 and -15 <= y <= 15 for x, y in f["geometry"]["coordinates"])
    calib["cameras"] = calib["cameras"][:4]
    (tmp_path / "four.json").write_text(json.dumps(calib))
    assert (
        main(
            [
                "predict",
                "--checkpoint",
                ckpt,
                "--images",
                *paths[:4],
                "--calib",
                str(tmp_path / "four.json"),
                "--out",
                str(out),
            ]
        )
        == 2
    )
    assert "do not match the checkpoint's rig" in capsys.readouterr().err


def test_predict_refuses_a_truncated_image_naming_it(trained_run, tiny_overrides, tmp_path, capsys):
    paths, _ = _write_user_inputs(tiny_overrides, tmp_path)
    victim = Path(paths[2])
    victim.write_bytes(victim.read_bytes()[:-100])
    ckpt = str(trained_run / "checkpoints" / "last.ckpt")
    args = ["predict", "--checkpoint", ckpt, "--images", *paths, "--calib", str(tmp_path / "calib.json")]
    assert main([*args, "--out", str(tmp_path / "pred")]) == 2  # was exit 0 with a grey half image
    assert f"image {victim} is a truncated PNG" in capsys.readouterr().err
    assert not (tmp_path / "pred").exists()
    victim.write_bytes(b"")  # a zero-byte file: was a cv2.error traceback
    assert main([*args, "--out", str(tmp_path / "pred")]) == 2
    err = capsys.readouterr().err
    assert f"image {victim} is empty (0 bytes)" in err and "Traceback" not in err
    assert not (tmp_path / "pred").exists()


def test_predict_resizes_native_images_and_rescales_k(trained_run, tiny_overrides, tmp_path):
    """Images at twice the model size (each pixel a 2 x 2 block) with K for that size give the prediction
    of the model-size images: the resize (area) and the K rescale really run."""
    from bimapper.engine.predict import Predictor
    from bimapper.rigs import load_rig

    paths, _ = _write_user_inputs(tiny_overrides, tmp_path)
    small_rig = load_rig(tmp_path / "calib.json")
    images = [cv2.cvtColor(cv2.imread(p), cv2.COLOR_BGR2RGB) for p in paths]
    predictor = Predictor.from_checkpoint(trained_run / "checkpoints" / "last.ckpt")
    small = predictor.predict(images, small_rig)
    h, w = small_rig.image_size_hw
    big_rig = small_rig.resized((2 * h, 2 * w))
    assert np.allclose(big_rig.cameras[1].intrinsics[0, 0], 2 * small_rig.cameras[1].intrinsics[0, 0])
    big = predictor.predict([np.repeat(np.repeat(i, 2, 0), 2, 1) for i in images], big_rig)
    assert np.allclose(big.probs, small.probs, atol=1e-5) and np.array_equal(big.index, small.index)
    again = predictor.predict([np.repeat(np.repeat(i, 2, 0), 2, 1) for i in images], small_rig.resized((2 * h, 2 * w)))
    assert np.array_equal(again.probs, big.probs)  # same input, same output (no hidden state)
    with pytest.raises(ConfigError, match="calibration says"):
        predictor.predict(images, big_rig)


def test_checkpoint_rebuilds_without_its_rig_file(tiny_overrides, tmp_path, capsys):
    """Trained with a rig JSON in a folder that is then deleted: the checkpoint's own rig rebuilds the model."""
    import shutil

    from bimapper.rigs import load_rig

    rig_dir = tmp_path / "rigs"
    rig_dir.mkdir()
    (rig_dir / "my-car.json").write_text(json.dumps(load_rig("nuscenes-n015").to_dict()))
    sets = sum([["--set", o] for o in [*tiny_overrides, f"data.rig={rig_dir / 'my-car.json'}", "train.epochs=1"]], [])
    assert (
        main(
            [
                "train",
                "--config",
                "tiny-cpu",
                *sets,
                "--set",
                "train.keep_checkpoints=last",
                "--out",
                str(tmp_path / "run"),
            ]
        )
        == 0
    )
    paths, _ = _write_user_inputs(tiny_overrides, tmp_path)
    shutil.rmtree(rig_dir)
    ckpt = str(tmp_path / "run" / "checkpoints" / "last.ckpt")
    args = ["predict", "--checkpoint", ckpt, "--images", *paths, "--calib", str(tmp_path / "calib.json")]
    assert main([*args, "--out", str(tmp_path / "pred")]) == 0
    assert np.load(tmp_path / "pred" / "bev_index.npy").shape == (80, 160)


def test_checkpoint_of_a_pretrained_run_rebuilds_without_the_imagenet_weights(trained_run, tmp_path):
    """A checkpoint whose config asks for ImageNet trunks from a file that is gone loads from its own weights."""
    from bimapper.engine import Predictor

    ckpt = torch.load(trained_run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)
    encoder = ckpt[CHECKPOINT_KEY]["config"]["model"]["encoder"]
    encoder.update(pretrained=True, weights_path=str(tmp_path / "gone" / "regnetx_004.pth"))
    torch.save(ckpt, tmp_path / "pretrained.ckpt")
    predictor = Predictor.from_checkpoint(tmp_path / "pretrained.ckpt")
    state = predictor.model.state_dict()
    assert len(state) > 100 and all(torch.equal(v, ckpt["state_dict"]["model." + k]) for k, v in state.items())


def test_interrupted_and_resumed_run_equals_the_uninterrupted_one(tiny_overrides, tmp_path):
    """Resumed at epoch 1 from the epoch-0 checkpoint, a CPU run is the uninterrupted run bit for bit:
    the sample order of every epoch, Adam's moments, the LR after the milestone (x0.1), the torch /
    numpy / Python RNG states, the validation metrics and the final weights."""
    import random

    import lightning as L

    class Probe(L.Callback):
        def __init__(self):
            self.seen, self.batches, self.val = None, {}, {}

        def on_train_batch_start(self, trainer, module, batch, batch_idx):
            self.batches.setdefault(trainer.current_epoch, []).append(batch["images"].double().sum().item())
            if trainer.current_epoch == 1 and self.seen is None:
                opt = trainer.optimizers[0]
                self.seen = {
                    "lr": opt.param_groups[0]["lr"],
                    "exp_avg": [opt.state_dict()["state"][k]["exp_avg"].clone() for k in (0, 1)],
                    "numpy": np.random.get_state()[1].copy(),
                    "python": random.getstate(),
                    "torch": torch.get_rng_state().clone(),
                }

        def on_validation_end(self, trainer, module):
            self.val[trainer.current_epoch] = float(trainer.callback_metrics["val/miou"])

    overrides = ["train.epochs=3", "train.milestones=[1]", "train.gamma=0.1", "train.samples_per_epoch=4"]
    cfg = load_config("tiny-cpu", tiny_overrides + overrides + ["data.synthetic.scenes={train: 3, val: 1, test: 1}"])
    full, resumed = Probe(), Probe()
    _, task_full = train(cfg, tmp_path / "full", enable_progress_bar=False, callbacks=[full])
    first = tmp_path / "full" / "checkpoints" / "epoch000.ckpt"  # train.keep_checkpoints: all
    assert torch.load(first, map_location="cpu", weights_only=True)["epoch"] == 0
    _, task_resumed = train(
        cfg, tmp_path / "resumed", resume=str(first), enable_progress_bar=False, callbacks=[resumed]
    )
    assert sorted(resumed.batches) == [1, 2] and len(full.batches[1]) == 2  # 4 samples, batch 2
    assert full.batches[0] != full.batches[1]  # the order changes from epoch to epoch
    assert {e: full.batches[e] for e in (1, 2)} == resumed.batches  # epoch k's order, also after resume
    a, b = full.seen, resumed.seen
    assert abs(a["lr"] - 0.1 * cfg.train.lr) < 1e-12 and b["lr"] == a["lr"]
    for x, y in zip(a["exp_avg"], b["exp_avg"], strict=True):
        assert x.abs().sum() > 0 and torch.equal(x, y)
    assert np.array_equal(a["numpy"], b["numpy"]) and a["python"] == b["python"]
    assert torch.equal(a["torch"], b["torch"])
    assert resumed.val == {e: full.val[e] for e in (1, 2)}
    final_a, final_b = task_full.model.state_dict(), task_resumed.model.state_dict()
    assert all(torch.equal(final_a[k], final_b[k]) for k in final_a)


def test_predict_over_a_scene_writes_one_map_per_frame(trained_run, tmp_path, capsys):
    ckpt = str(trained_run / "checkpoints" / "last.ckpt")
    out = tmp_path / "seq"
    assert main(["predict", "--checkpoint", ckpt, "--scene", "0", "--split", "val", "--out", str(out)]) == 0
    frames = sorted(p.name for p in out.iterdir())
    assert frames == ["frame_000", "frame_001"]  # the tiny split: 2 frames per scene
    for f in frames:
        assert {p.name for p in (out / f).iterdir()} == {"bev.png", "bev_index.npy", "bev_probs.npy", "vectors.geojson"}
    assert "wrote 2 frames of val scene 0" in capsys.readouterr().out
    assert main(["predict", "--checkpoint", ckpt, "--scene", "9", "--out", str(out)]) == 2
    assert main(["predict", "--checkpoint", ckpt, "--out", str(out)]) == 2  # neither --images nor --scene
    # a recorded drive of the user's own: the same files per frame
    from bimapper.engine import Predictor

    cfg = Predictor.from_checkpoint(ckpt).cfg
    write_drive(tmp_path, cfg, make_dataset(cfg, "val"), 2)
    drive = ["--sequence", str(tmp_path / "drive.json")]
    assert main(["predict", "--checkpoint", ckpt, *drive, "--out", str(tmp_path / "mine")]) == 0
    assert sorted(p.name for p in (tmp_path / "mine").iterdir()) == ["frame_000", "frame_001"]
    assert {p.name for p in (tmp_path / "mine" / "frame_001").iterdir()} >= {"bev.png", "vectors.geojson"}
    assert main(["predict", "--checkpoint", ckpt, *drive, "--scene", "0", "--out", str(out)]) == 2  # one source


def test_viz_drive_writes_one_clip_frame_per_scene_frame(trained_run, tmp_path):
    from PIL import Image

    ckpt = str(trained_run / "checkpoints" / "last.ckpt")
    out = tmp_path / "drive.gif"
    assert main(["viz", "drive", "--checkpoint", ckpt, "--split", "val", "--scene", "0", "--out", str(out)]) == 0
    clip = Image.open(out)
    assert clip.n_frames == 2 and clip.size[0] > 3 * clip.size[1]  # the tiny split: 2 frames per scene
    assert main(["viz", "drive", "--checkpoint", ckpt, "--split", "val", "--scene", "5", "--out", str(out)]) == 2
    assert main(["viz", "drive", "--checkpoint", ckpt, "--split", "val", "--out", str(tmp_path / "d.avi")]) == 2


def test_viz_prediction_panel(trained_run, tmp_path, capsys):
    out = tmp_path / "panel.png"
    assert (
        main(
            [
                "viz",
                "prediction",
                "--checkpoint",
                str(trained_run / "checkpoints" / "last.ckpt"),
                "--split",
                "val",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_resume_continues_at_the_next_epoch(tiny_overrides, tmp_path):
    cfg = load_config("tiny-cpu", tiny_overrides + ["train.epochs=1", "train.keep_checkpoints=last"])
    first, _ = train(cfg, tmp_path, enable_progress_bar=False)
    assert first.current_epoch == 1
    assert [p.name for p in (tmp_path / "checkpoints").iterdir()] == ["last.ckpt"]
    cfg2 = load_config("tiny-cpu", tiny_overrides + ["train.epochs=2"])
    second, _ = train(cfg2, tmp_path, resume=str(tmp_path / "checkpoints" / "last.ckpt"), enable_progress_bar=False)
    assert second.current_epoch == 2
    rows = _csv(tmp_path)
    assert any(r.get("train/aml_gv_to_lv_epoch") for r in rows if r["epoch"] == "1")  # the schedule after resume


@pytest.mark.slow
def test_ddp_two_cpu_processes(tiny_overrides, tmp_path):
    """2 gloo processes: train.samples_per_epoch holds (global, not per rank), and the logged validation
    mIoU, pooled over the ranks on an odd number of samples (no padding), equals `bimapper eval` of the
    same checkpoint on the same samples."""
    from bimapper.engine.evaluate import evaluate_checkpoint

    extra = ["train.devices=2", "train.accelerator=cpu", "data.synthetic.scenes={train: 2, val: 2, test: 1}"]
    extra += ["train.samples_per_epoch=2", "train.val_samples=3"]
    sets = sum([["--set", o] for o in tiny_overrides + extra], [])
    cmd = [sys.executable, "-m", "bimapper.cli", "train", "--config", "tiny-cpu", *sets, "--out", str(tmp_path)]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "trained 2 epochs" in done.stdout
    last = tmp_path / "checkpoints" / "last.ckpt"
    # 2 samples per epoch over 2 ranks at batch 1 each: one step per epoch (Lightning's own sampler swap
    # would have taken the whole 4-sample split: two)
    assert torch.load(last, map_location="cpu", weights_only=True)["global_step"] == 2
    logged = [float(r["val/miou"]) for r in _csv(tmp_path) if r.get("val/miou")]
    assert len(logged) == 2
    evaluated = evaluate_checkpoint(last, limit=3)
    assert evaluated["samples"] == 3
    assert abs(logged[-1] - evaluated["miou"]) < 1e-6, (logged, evaluated["miou"])


def test_export_weights_is_smaller_and_predicts_the_same(trained_run, tmp_path, capsys):
    from bimapper.engine import Predictor

    ckpt = trained_run / "checkpoints" / "last.ckpt"
    out = tmp_path / "shared" / "model.pt"
    assert main(["export-weights", "--checkpoint", str(ckpt), "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    saved = torch.load(out, map_location="cpu", weights_only=True)
    assert set(saved) == {"state_dict", CHECKPOINT_KEY} and "rng" not in saved[CHECKPOINT_KEY]
    assert out.stat().st_size < 0.6 * ckpt.stat().st_size  # no Adam moments (2 x the weights)
    a, b = Predictor.from_checkpoint(ckpt), Predictor.from_checkpoint(out)
    batch = collate([make_dataset(a.cfg, "val")[0]])
    assert torch.equal(a.forward(batch)["bev_logits"], b.forward(batch)["bev_logits"])
    assert main(["eval", "--checkpoint", str(out), "--out", str(tmp_path / "eval")]) == 0
