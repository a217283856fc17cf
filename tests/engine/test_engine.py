"""End to end through the CLI on a tiny synthetic set: train -> checkpoint -> eval -> predict -> viz,
resume, 2-process DDP, and an overfit test of model + losses + ground truth."""

import csv
import json
import os
import subprocess
import sys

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
from bimapper.losses import BiMapperLoss
from bimapper.metrics import IoUAccumulator
from bimapper.models import build_model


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


def test_eval_writes_metrics(trained_run, tmp_path, capsys):
    out = tmp_path / "eval"
    assert main(["eval", "--checkpoint", str(trained_run / "checkpoints" / "last.ckpt"), "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["samples"] == 2 and m["split"] == "val" and len(m["iou"]) == 4 and len(m["cd"]) == 4
    assert m["line_width_m"] == 2 * 0.375
    assert "divider IoU | CD_p | CD_L | CD" in (out / "metrics.md").read_text()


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


def test_resume_restores_optimizer_schedule_and_rng(tiny_overrides, tmp_path):
    """Resumed at epoch 1 from the epoch-0 checkpoint, the first step of epoch 1 sees the state of an
    uninterrupted run: Adam's moments, the LR after the milestone (x0.1), the numpy and Python RNG
    states; the torch RNG is the checkpoint's (an uninterrupted run has drawn one DataLoader seed from it
    by then: docs/training.md)."""
    import random

    import lightning as L

    class Probe(L.Callback):
        def __init__(self):
            self.seen = None

        def on_train_batch_start(self, trainer, module, batch, batch_idx):
            if trainer.current_epoch == 1 and self.seen is None:
                opt = trainer.optimizers[0]
                self.seen = {
                    "lr": opt.param_groups[0]["lr"],
                    "exp_avg": [opt.state_dict()["state"][k]["exp_avg"].clone() for k in (0, 1)],
                    "numpy": np.random.get_state()[1].copy(),
                    "python": random.getstate(),
                    "torch": torch.get_rng_state().clone(),
                }

    from lightning.pytorch.callbacks import ModelCheckpoint

    cfg = load_config("tiny-cpu", tiny_overrides + ["train.epochs=2", "train.milestones=[1]", "train.gamma=0.1"])
    full, resumed = Probe(), Probe()
    keep = ModelCheckpoint(dirpath=str(tmp_path / "ckpt"), save_top_k=-1, filename="e{epoch}")
    train(cfg, tmp_path / "full", enable_progress_bar=False, callbacks=[full, keep], logger=False)
    first = sorted((tmp_path / "ckpt").glob("*.ckpt"))[0]
    ckpt = torch.load(first, map_location="cpu", weights_only=True)
    assert ckpt["epoch"] == 0
    train(cfg, tmp_path / "resumed", resume=str(first), enable_progress_bar=False, callbacks=[resumed], logger=False)
    a, b = full.seen, resumed.seen
    assert abs(a["lr"] - 0.1 * cfg.train.lr) < 1e-12 and b["lr"] == a["lr"]
    for x, y in zip(a["exp_avg"], b["exp_avg"], strict=True):
        assert x.abs().sum() > 0 and torch.equal(x, y)
    assert np.array_equal(a["numpy"], b["numpy"]) and a["python"] == b["python"]
    assert torch.equal(b["torch"], ckpt[CHECKPOINT_KEY]["rng"]["torch"])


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
    sets = sum([["--set", o] for o in tiny_overrides + ["train.devices=2", "train.accelerator=cpu"]], [])
    cmd = [sys.executable, "-m", "bimapper.cli", "train", "--config", "tiny-cpu", *sets, "--out", str(tmp_path)]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert (tmp_path / "checkpoints" / "last.ckpt").is_file()
    assert "trained 2 epochs" in done.stdout


@pytest.mark.slow
def test_overfit_one_batch(tiny_overrides):
    torch.manual_seed(0)
    cfg = load_config("tiny-cpu", tiny_overrides)
    batch = collate([make_dataset(cfg, "train")[0]])
    model = build_model(cfg)
    opt, loss_fn = torch.optim.Adam(model.parameters(), lr=2e-3), BiMapperLoss(cfg)
    best = 0.0
    for step in range(1, 401):
        model.train()
        opt.zero_grad()
        loss_fn(model(batch), batch, 5)["loss"].backward()
        opt.step()
        if step % 50 == 0:
            model.eval()
            with torch.no_grad():
                acc = IoUAccumulator(4, [1, 2, 3])
                acc.update(model(batch)["bev_logits"], batch["bev_gt"])
                classes_present = [c for c in (1, 2, 3) if batch["bev_gt"][:, c].any()]
                iou = acc.compute()["iou"]
                best = max(best, float(np.mean([iou[c] for c in classes_present])))
            if best >= 0.9:
                break
    assert best >= 0.9, f"IoU {best:.3f} after {step} steps"
