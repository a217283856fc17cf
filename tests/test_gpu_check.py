"""``bimapper gpu-check --dry-run``: every stage of the GPU check runs on the CPU (tiny preset), one
table comes out, and a failing or overrunning stage makes the exit status non-zero."""

from __future__ import annotations

import json
import time

import pytest

from bimapper.cli import main


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("gpu-check")


@pytest.mark.slow
def test_the_dry_run_runs_every_stage_and_prints_one_table(work, tmp_path, capsys):
    rows_file = tmp_path / "rows.json"
    assert main(["gpu-check", "--dry-run", "--work", str(work), "--json", str(rows_file)]) == 0
    out = capsys.readouterr().out
    rows = json.loads(rows_file.read_text())
    assert [r["stage"] for r in rows] == ["train", "train", "train", "nuscenes", "eval", "latency", "ddp"]
    assert all(r["status"] == "ok" for r in rows)
    assert [r["what"].split(",")[0] for r in rows[:3]] == ["bimapper", "lss", "hdmapnet"]
    assert all(r["steps"] == 2 and r["samples_per_s"] > 0 for r in rows[:4])
    assert rows[4]["miou_device"] == rows[4]["miou_cpu"] and rows[4]["max_abs_logit_diff"] == 0.0
    assert set(rows[5]["median_s"]) == {"eager", "memory"} and rows[6]["steps"] >= 1
    assert out.count("| ok |") == 7 and "gpu-check on CPU (dry run, tiny preset)" in out


def test_a_failing_or_overrunning_stage_fails_the_check(work, monkeypatch, capsys):
    from bimapper.bench.gpu import GpuCheck

    def broken(self, cfgs):
        raise RuntimeError("CUDA error: an illegal memory access")

    def stuck(self, cfgs):
        time.sleep(5)
        return []

    monkeypatch.setattr(GpuCheck, "stage_train", broken)
    monkeypatch.setattr(GpuCheck, "stage_ddp", stuck)
    args = ["gpu-check", "--dry-run", "--work", str(work), "--stages", "train,ddp", "--stage-limit", "0.1"]
    monkeypatch.setattr("bimapper.bench.gpu._GRACE_S", 0.5)
    assert main(args) == 1
    out = capsys.readouterr().out
    assert "| train | train | RuntimeError: CUDA error: an illegal memory access | FAILED |" in out
    assert "| ddp | ddp | StageTimeoutError: ran past its limit" in out
    assert main(["gpu-check", "--dry-run", "--stages", "train,warp"]) == 2
