"""Run folders: never two runs mixed, metric history kept across resumes, atomic checkpoint writes,
no code from a checkpoint, no resume under another recipe."""

import csv
import os
import re
import shutil

import pytest
import torch

from bimapper.cli import main
from bimapper.config import load_config
from bimapper.engine import train
from bimapper.engine.run_folder import AtomicCheckpointIO, RunFolderError, prepare_run_folder


def _rows(run):
    with (run / "csv" / "metrics.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def _sets(overrides):
    return sum([["--set", o] for o in overrides], [])


def test_an_existing_run_folder_is_refused_unless_resumed_or_forced(trained_run, tiny_overrides, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(trained_run, run)
    before = {p.relative_to(run): p.read_bytes() for p in run.rglob("*") if p.is_file()}
    args = ["train", "--config", "tiny-cpu", *_sets([*tiny_overrides, "seed=7", "train.epochs=1"]), "--out", str(run)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"run folder {run} already holds a run" in err and "--resume" in err and "--force" in err
    assert {p.relative_to(run): p.read_bytes() for p in run.rglob("*") if p.is_file()} == before  # untouched
    assert main([*args, "--force"]) == 0
    out = capsys.readouterr().out  # not a terminal: one line per epoch instead of a redrawn bar
    assert re.search(r"^epoch 1/1, train loss [0-9.]+, val loss [0-9.]+, val mIoU [0-9.]+, \d+ s$", out, re.M), out
    assert "seed: 7" in (run / "config.yaml").read_text()
    names = sorted(p.name for p in (run / "checkpoints").iterdir())
    assert names == ["epoch000.ckpt", "last.ckpt"]  # the old run's epoch001.ckpt is gone, no -v1 copy
    assert {r["epoch"] for r in _rows(run) if r["epoch"]} == {"0"}  # only the new run's history


def test_resume_keeps_the_metric_history_and_drops_the_killed_epoch(trained_run, tiny_overrides, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(trained_run, run)
    history = _rows(run)
    assert {r["epoch"] for r in history if r["epoch"]} == {"0", "1"}
    with (run / "csv" / "metrics.csv").open("a", newline="") as f:  # a row of an epoch a kill cut short
        csv.DictWriter(f, fieldnames=list(history[0])).writerow({**history[-1], "epoch": "2", "step": "999"})
    (run / "checkpoints" / ".last.ckpt.4242.tmp").write_bytes(b"half a checkpoint")  # a killed save's leftover
    cfg = load_config("tiny-cpu", [*tiny_overrides, "train.epochs=3"])
    trainer, _ = train(cfg, run, resume=str(run / "checkpoints" / "last.ckpt"), enable_progress_bar=False)
    assert trainer.current_epoch == 3
    rows = _rows(run)
    keys = [k for k in history[0] if k in rows[0]]
    assert [{k: r[k] for k in keys} for r in rows[: len(history)]] == [{k: r[k] for k in keys} for r in history]
    assert "999" not in {r["step"] for r in rows}
    assert any(r["epoch"] == "2" and r.get("val/miou") for r in rows)  # the resumed epoch logged again
    assert not list((run / "checkpoints").glob(".*"))


def test_a_killed_checkpoint_write_leaves_the_previous_checkpoint(tmp_path, monkeypatch):
    io, path = AtomicCheckpointIO(), tmp_path / "checkpoints" / "last.ckpt"
    io.save_checkpoint({"bimapper": {}, "state_dict": {"w": torch.ones(3)}}, path)
    real_save = torch.save

    def dies_halfway(obj, f, *args, **kwargs):
        f.write(b"PK\x03\x04 partial")
        raise KeyboardInterrupt  # the process is stopped in the middle of the write

    monkeypatch.setattr(torch, "save", dies_halfway)
    with pytest.raises(KeyboardInterrupt):
        io.save_checkpoint({"bimapper": {}, "state_dict": {"w": torch.zeros(3)}}, path)
    monkeypatch.setattr(torch, "save", real_save)
    assert torch.equal(io.load_checkpoint(path)["state_dict"]["w"], torch.ones(3))
    assert [p.name for p in path.parent.iterdir()] == ["last.ckpt"]  # no temp file left either


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_resume_from_a_malicious_checkpoint_never_runs_its_code(tiny_overrides, tmp_path, monkeypatch, capsys):
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil.ckpt"
    torch.save({"bimapper": {"config": {}}, "state_dict": {}, "epoch": 0, "x": _Payload(marker)}, evil)
    monkeypatch.setenv("TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD", "1")  # torch.load's default turned unsafe
    args = ["train", "--config", "tiny-cpu", *_sets(tiny_overrides), "--resume", str(evil)]
    args += ["--out", str(tmp_path / "r")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"checkpoint {evil} cannot be read" in err and "weights-only" in err
    assert not marker.exists() and not (tmp_path / "r").exists()  # no payload ran, nothing was written


@pytest.mark.parametrize(
    ("override", "named"),
    [("train.lr=0.5", "train.lr is 0.001 in the checkpoint but 0.5"), ("model.channels=16", "model.channels is 32")],
)
def test_resume_under_another_recipe_is_refused(trained_run, tiny_overrides, tmp_path, override, named):
    cfg = load_config("tiny-cpu", [*tiny_overrides, "train.epochs=3", override])
    with pytest.raises(RunFolderError, match=named):
        train(cfg, tmp_path / "r", resume=str(trained_run / "checkpoints" / "last.ckpt"))
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 truncated", os.urandom(256)])
def test_unreadable_checkpoints_are_errors_naming_the_file(tmp_path, content, capsys):
    bad = tmp_path / "bad.ckpt"
    bad.write_bytes(content)
    assert main(["eval", "--checkpoint", str(bad), "--out", str(tmp_path / "eval")]) == 2
    assert f"checkpoint {bad} cannot be read ({len(content)} bytes)" in capsys.readouterr().err
    assert not (tmp_path / "eval").exists()


def test_stale_temp_files_are_removed_and_force_clears_only_the_run(tmp_path):
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (run / "checkpoints" / ".epoch003.ckpt.77.tmp").write_bytes(b"x")
    (run / "checkpoints" / "epoch002.ckpt").write_bytes(b"x")  # a run: it has a checkpoint
    (run / "notes.txt").write_text("mine")
    with pytest.raises(RunFolderError, match="already holds a run"):
        prepare_run_folder(run)
    prepare_run_folder(run, force=True)
    assert sorted(p.name for p in run.iterdir()) == ["notes.txt"]  # the user's own file stays


def test_relative_paths_are_stored_absolute_so_a_checkpoint_works_from_any_folder(tmp_path, monkeypatch):
    from bimapper.engine.evaluate import evaluate_checkpoint

    from .conftest import TINY

    work, elsewhere = tmp_path / "work", tmp_path / "elsewhere"
    work.mkdir(), elsewhere.mkdir()
    monkeypatch.chdir(work)
    cfg = load_config("tiny-cpu", [*TINY, "train.epochs=1", "data.synthetic.cache=data", "gt.cache=gt"])
    train(cfg, "run", enable_progress_bar=False)
    stored = load_config(work / "run" / "config.yaml")
    assert (stored.gt.cache, stored.data.synthetic.cache) == (str(work / "gt"), str(work / "data"))
    monkeypatch.chdir(elsewhere)
    evaluate_checkpoint(work / "run" / "checkpoints" / "last.ckpt", limit=1)
    assert list(elsewhere.iterdir()) == []  # the GT cache it reads and writes is the run's, not ./gt


def test_weights_that_do_not_fit_the_stored_config_are_a_clear_error(trained_run, tmp_path, capsys):
    from bimapper.engine.module import CHECKPOINT_KEY

    ckpt = torch.load(trained_run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)
    ckpt[CHECKPOINT_KEY]["config"]["model"]["channels"] = 16  # edited config, the weights of C = 32
    torch.save(ckpt, tmp_path / "edited.ckpt")
    assert main(["eval", "--checkpoint", str(tmp_path / "edited.ckpt"), "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err
    assert f"checkpoint {tmp_path / 'edited.ckpt'}: its weights do not fit the model its config builds" in err
    assert "size mismatch" in err and "Traceback" not in err


@pytest.mark.slow
def test_runs_killed_mid_epoch_or_mid_save_resume_to_the_uninterrupted_result(trained_run, tiny_overrides, tmp_path):
    """SIGKILL after the first batch of epoch 1 (with keep_checkpoints=last, the demo's: last.ckpt is
    there after epoch 0), and halfway through writing epoch 1's checkpoint (with TMPDIR on another
    folder); resumed from last.ckpt in the same run folder, each run ends with the
    uninterrupted run's (``trained_run``, the same 2 epochs) weights and per-epoch metrics, bit for bit,
    and keeps epoch 0's history."""
    import json
    import signal
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]

    def run(out, mode, env=None, extra=()):
        cmd = [sys.executable, "-m", "tests.engine.crash_worker", str(out), mode, json.dumps([*tiny_overrides, *extra])]
        threads = {"OMP_NUM_THREADS": str(torch.get_num_threads())}  # as this process: the same sums, bit for bit
        env = {**os.environ, **threads, **(env or {})}
        return subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True)

    def val_miou(folder):
        return {r["epoch"]: r["val/miou"] for r in _rows(folder) if r.get("val/miou")}

    reference = torch.load(trained_run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)
    elsewhere = tmp_path / "tmpdir"
    elsewhere.mkdir()
    # keep_checkpoints=last (the demo's) also writes last.ckpt after every epoch, not only at the end
    cases = [("mid_epoch", None, ["train.keep_checkpoints=last"]), ("during_save", {"TMPDIR": str(elsewhere)}, [])]
    for mode, env, extra in cases:
        out = tmp_path / mode
        killed = run(out, mode, env, extra)
        assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
        last = out / "checkpoints" / "last.ckpt"
        assert torch.load(last, map_location="cpu", weights_only=True)["epoch"] == 0  # the previous good copy
        if mode == "during_save":
            assert len(list((out / "checkpoints").glob(".epoch001.ckpt.*.tmp"))) == 1  # the half-written file
        epoch0 = [r for r in _rows(out) if r["epoch"] == "0"]
        train(load_config("tiny-cpu", [*tiny_overrides, *extra]), out, resume=str(last), enable_progress_bar=False)
        final = torch.load(last, map_location="cpu", weights_only=True)
        assert final["epoch"] == reference["epoch"] == 1, mode
        assert all(torch.equal(final["state_dict"][k], v) for k, v in reference["state_dict"].items()), mode
        assert val_miou(out) == val_miou(trained_run), mode
        kept = [{k: r[k] for k in epoch0[0]} for r in _rows(out) if r["epoch"] == "0"]
        assert kept == epoch0  # no epoch before the kill is lost (columns may have been added since)
        assert not list((out / "checkpoints").glob(".*"))


def test_a_torch_file_that_is_not_a_bimapper_checkpoint_and_predict_into_a_file(
    trained_run, tiny_overrides, tmp_path, capsys
):
    from .test_engine import _write_user_inputs

    torch.save({"state_dict": {"w": torch.ones(2)}}, tmp_path / "other.ckpt")
    assert main(["eval", "--checkpoint", str(tmp_path / "other.ckpt"), "--out", str(tmp_path / "e")]) == 2
    assert f"{tmp_path / 'other.ckpt'} is not a bimapper checkpoint" in capsys.readouterr().err
    paths, _ = _write_user_inputs(tiny_overrides, tmp_path)
    (tmp_path / "taken").write_text("a file")
    ckpt = str(trained_run / "checkpoints" / "last.ckpt")
    args = ["predict", "--checkpoint", ckpt, "--images", *paths, "--calib", str(tmp_path / "calib.json")]
    assert main([*args, "--out", str(tmp_path / "taken")]) == 2
    assert f"--out: {tmp_path / 'taken'} is a file, expected a folder" in capsys.readouterr().err
    assert (tmp_path / "taken").read_text() == "a file"
