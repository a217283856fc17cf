"""Runs that would have lied or left debris: a resume onto other data, a failed start, evaluation
overrides that cannot apply, a full disk, two trainings at once, bad calibration at inference
(docs/RELIABILITY.md, round 3)."""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch

from bimapper.cli import main
from bimapper.config import load_config
from bimapper.engine import train
from bimapper.engine.run_folder import AtomicCheckpointIO, RunFolderError, prepare_run_folder, run_lock
from bimapper.errors import BatchError, BimapperError


def _snapshot(run):
    return {p.relative_to(run): p.read_bytes() for p in run.rglob("*") if p.is_file()}


@pytest.mark.parametrize(
    ("override", "named"),
    [
        ("seed=5", r"seed is 0 in the checkpoint but 5 in the config; a resumed run continues the checkpoint's"),
        ("data.synthetic.frames=3", r"data\.synthetic\.frames is 2 in the checkpoint but 3"),
        ("gt.line_width=3", r"gt\.line_width is 2 in the checkpoint but 3"),
    ],
)
def test_a_resume_onto_another_seed_or_data_is_refused_before_anything_is_written(
    trained_run, tiny_overrides, tmp_path, override, named
):
    run = tmp_path / "run"
    shutil.copytree(trained_run, run)
    before = _snapshot(run)
    cfg = load_config("tiny-cpu", [*tiny_overrides, "train.epochs=3", override])
    with pytest.raises(RunFolderError, match=named):
        train(cfg, run, resume=str(run / "checkpoints" / "last.ckpt"))
    assert _snapshot(run) == before  # config.yaml not rewritten, no TensorBoard file added


def test_a_resume_may_move_its_caches(trained_run, tiny_overrides, tmp_path):
    from bimapper.config import with_absolute_paths
    from bimapper.engine.run_folder import check_resume

    moved = [o for o in tiny_overrides if not o.startswith(("data.synthetic.cache", "gt.cache"))]
    cfg = with_absolute_paths(load_config("tiny-cpu", [*moved, f"gt.cache={tmp_path / 'gt'}"]))
    assert check_resume(cfg, trained_run / "checkpoints" / "last.ckpt")["epoch"] == 1


def test_a_folder_that_a_failed_start_left_is_not_a_run(tmp_path, capsys):
    run = tmp_path / "run"
    (run / "tensorboard").mkdir(parents=True)
    (run / "config.yaml").write_text("seed: 0\n")
    (run / "checkpoints").mkdir()  # a start that failed before its first checkpoint (offline weights, say)
    prepare_run_folder(run)  # no --force, no advice to resume a checkpoint that does not exist
    assert sorted(p.name for p in run.iterdir()) == []
    (run / "checkpoints").mkdir()
    (run / "checkpoints" / "last.ckpt").write_bytes(b"x")
    (run / "config.yaml").write_text("seed: 0\n")
    with pytest.raises(RunFolderError, match=r"already holds a run .*--resume .*last\.ckpt"):
        prepare_run_folder(run)


def test_train_out_an_existing_file_is_a_clear_error(tiny_overrides, tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.write_text("a file")
    args = ["train", "--config", "tiny-cpu", "--set", "train.epochs=1", "--out", str(taken)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"--out {taken} is a file, not a folder" in err and "Traceback" not in err
    assert taken.read_text() == "a file" and not (tmp_path / "taken.lock").exists()


@pytest.mark.parametrize(
    ("override", "named"),
    [
        ("model.channels=16", "model.channels"),
        ("grid.xbound=[-24.0,24.0,0.375]", "grid.xbound"),
        ("train.epochs=30", "train.epochs"),
    ],
)
def test_eval_refuses_overrides_a_trained_model_cannot_take(trained_run, tmp_path, capsys, override, named):
    ckpt = str(trained_run / "checkpoints" / "last.ckpt")
    assert main(["eval", "--checkpoint", ckpt, "--set", override, "--limit", "1", "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err
    assert f"--set {named}: the checkpoint {ckpt} was trained with" in err and "cannot apply" in err
    assert not (tmp_path / "e").exists()


def test_eval_applies_data_and_protocol_overrides(trained_run, tmp_path, capsys):
    ckpt = str(trained_run / "checkpoints" / "last.ckpt")
    args = ["eval", "--checkpoint", ckpt, "--limit", "1", "--set", "gt.line_width=3", "--out", str(tmp_path / "e")]
    assert main(args) == 0
    assert json.loads((tmp_path / "e" / "metrics.json").read_text())["line_width_px"] == 3


def _full_disk(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_during_a_checkpoint_write_is_one_line_and_keeps_the_last_checkpoint(tmp_path, monkeypatch):
    io = AtomicCheckpointIO()
    path = tmp_path / "checkpoints" / "last.ckpt"
    io.save_checkpoint({"epoch": 1}, path)
    monkeypatch.setattr(torch, "save", _full_disk)
    with pytest.raises(BimapperError) as info:
        io.save_checkpoint({"epoch": 2}, path)
    message = str(info.value)
    assert f"cannot write checkpoint {path}: no space left on the device of {path.parent}" in message
    assert "MiB free" in message and "\n" not in message
    assert torch.load(path, weights_only=True)["epoch"] == 1 and sorted(p.name for p in path.parent.iterdir()) == [
        "last.ckpt"
    ]


def test_synth_and_prepare_gt_on_a_full_disk_leave_no_temp_files(tmp_path, monkeypatch, capsys):
    import pathlib

    args = ["synth", "--split", "val", "--scenes", "1", "--frames", "1", "--size", "64x176", "--out", str(tmp_path)]
    args += ["--set", "data.synthetic.towns={val: 1}"]
    real = pathlib.Path.write_text

    def half_then_full(self, text, *a, **k):
        if self.name.endswith(".tmp") and "sample.json" in self.name:
            real(self, text[:10], *a, **k)
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, text, *a, **k)

    monkeypatch.setattr(pathlib.Path, "write_text", half_then_full)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "cannot write sample record" in err and "no space left on the device of" in err and "MiB free" in err
    assert not [p for p in tmp_path.rglob("*") if ".tmp" in p.name]
    monkeypatch.undo()
    from bimapper.gt.provider import GTProvider

    monkeypatch.setattr(np, "savez_compressed", lambda path, **arrays: (open(path, "wb").write(b"PK"), _full_disk()))
    entry = tmp_path / "gt" / "ab" / "entry.npz"
    with pytest.raises(BimapperError, match="cannot write ground-truth cache entry .*no space left"):
        GTProvider.store(
            entry, {k: np.zeros(2, np.uint8) for k in ("bev_index", "instances", "camplane", "camplane_valid")}
        )
    assert not list((tmp_path / "gt").rglob("*.npz"))


_HOLD = """
import sys, time
from pathlib import Path
from bimapper.engine.run_folder import run_lock
sys.stdout.write("ready\\n"); sys.stdout.flush()
while not Path(sys.argv[2]).exists():
    time.sleep(0.01)
try:
    with run_lock(Path(sys.argv[1])):
        print("took", flush=True)
        time.sleep(1.5)
except Exception as exc:
    print("refused:", exc, flush=True)
"""


def test_two_trainings_started_at_the_same_moment_one_takes_the_folder(tmp_path):
    run, go = tmp_path / "run", tmp_path / "go"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    procs = [
        subprocess.Popen([sys.executable, "-c", _HOLD, str(run), str(go)], stdout=subprocess.PIPE, text=True, env=env)
        for _ in range(2)
    ]
    for p in procs:
        assert p.stdout.readline() == "ready\n"
    go.touch()  # both try at the same moment
    outs = sorted(p.communicate(timeout=60)[0] for p in procs)
    assert outs[0].startswith("refused:") and "in use by process" in outs[0] and outs[1] == "took\n"
    with run_lock(run):  # a holder that lives: `bimapper train --out` is refused, nothing written
        child = subprocess.run(
            [sys.executable, "-m", "bimapper.cli", "train", "--config", "tiny-cpu", "--out", str(run)],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
        )
        assert child.returncode == 2 and f"{run}: in use by process {os.getpid()}" in child.stderr
        assert not (run / "config.yaml").exists()


# ---- calibration at inference: the same checks and messages for PyTorch and onnxruntime ----------------

BAD_CALIBRATION = [
    ("k_shape_3x4", r"'intrinsics': expected shape \(B, N, 3, 3\) = \(1, 6, 3, 3\) for the images, got \(1, 6, 3, 4\)"),
    ("k_no_batch", r"'intrinsics': expected shape .* got \(6, 3, 3\)"),
    ("t_shape_3x4", r"'ego_T_cam': expected shape \(B, N, 4, 4\) = \(1, 6, 4, 4\) for the images, got \(1, 6, 3, 4\)"),
    ("t_extra_camera", r"'ego_T_cam': expected shape .* got \(1, 7, 4, 4\)"),
    ("batch_mismatch", r"'intrinsics': expected shape .* = \(1, 6, 3, 3\) for the images, got \(2, 6, 3, 3\)"),
    (
        "k_zeros",
        r"'intrinsics': sample 0, camera 0 is not \[\[fx, s, cx\], \[0, fy, cy\], \[0, 0, 1\]\] with fx, fy > 0",
    ),
    ("k_nan", r"'intrinsics': values must be finite numbers"),
    ("t_not_rigid", r"'ego_T_cam': sample 0, camera 2 is not a rigid transform"),
]


def _bad(kind: str, k: torch.Tensor, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    k, t = k.clone(), t.clone()
    if kind == "k_shape_3x4":
        k = torch.cat([k, torch.zeros(*k.shape[:-1], 1)], -1)
    elif kind == "k_no_batch":
        k = k[0]
    elif kind == "t_shape_3x4":
        t = t[..., :3, :]
    elif kind == "t_extra_camera":
        t = torch.cat([t, t[:, :1]], 1)
    elif kind == "batch_mismatch":
        k = k.expand(2, -1, -1, -1)
    elif kind == "k_zeros":
        k[:] = 0
    elif kind == "k_nan":
        k[0, 3, 0, 0] = float("nan")
    elif kind == "t_not_rigid":
        t[0, 2, :3, :3] *= 2.0
    return k, t


@pytest.fixture(scope="module")
def runtime_and_predictor(trained_run, trained_onnx):
    from bimapper.deploy.onnx_export import OnnxPredictor
    from bimapper.engine.predict import Predictor

    predictor = Predictor.from_checkpoint(trained_run / "checkpoints" / "last.ckpt")
    return OnnxPredictor(trained_onnx), predictor


@pytest.mark.parametrize(("kind", "message"), BAD_CALIBRATION, ids=[k for k, _ in BAD_CALIBRATION])
def test_bad_calibration_is_refused_by_onnx_and_pytorch_alike(runtime_and_predictor, kind, message):
    runtime, predictor = runtime_and_predictor
    h, w = predictor.cfg.data.image_size_hw
    rig = predictor.rig.resized((h, w))
    images = torch.zeros(1, len(rig), 3, h, w, dtype=torch.uint8)
    k, t = _bad(kind, rig.intrinsics()[None], rig.ego_T_cam()[None])
    with pytest.raises(BatchError, match=message) as onnx_error:
        runtime.logits(images.numpy(), k.numpy(), t.numpy())
    with pytest.raises(BatchError) as torch_error:
        predictor.forward({"images": images, "intrinsics": k, "ego_T_cam": t})
    assert str(torch_error.value) == str(onnx_error.value)


def test_bf16_autocast_trains_with_clipping_and_the_fused_optimiser(tiny_overrides, tmp_path):
    """The GPU default (bf16-mixed, fused Adam, grad_clip 35) on the CPU: Lightning's mixed-precision
    plugin refused to clip a fused optimiser's gradients, so every GPU run stopped at its first step."""
    cfg = load_config("tiny-cpu", [*tiny_overrides, "train.epochs=1", "train.precision=bf16-mixed"])
    trainer, task = train(cfg, tmp_path / "run", enable_progress_bar=False)
    assert trainer.global_step == 1 and trainer.precision == "bf16-mixed"
    assert task.optimizers().optimizer.defaults["fused"] and cfg.train.grad_clip == 35.0
    assert (tmp_path / "run" / "checkpoints" / "last.ckpt").is_file()
