"""The CLI, called in-process."""

import pytest

from bimapper import __version__
from bimapper.cli import main
from bimapper.config import load_config


def test_version_and_help(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"bimapper {__version__}"
    assert main([]) == 0
    out = capsys.readouterr().out
    for name in ("demo", "rigs", "config"):
        assert name in out


def test_rigs_lists_and_describes(capsys, tmp_path):
    assert main(["rigs"]) == 0
    assert "nuscenes-n015: 6 cameras, 1600 x 900 px" in capsys.readouterr().out
    assert main(["rigs", "cam2bev-1_FRLR"]) == 0
    out = capsys.readouterr().out
    assert "left" in out and "90.00" in out
    bad = tmp_path / "rig.json"
    bad.write_text('{"image_size_hw": [10, 10], "cameras": []}')
    assert main(["rigs", str(bad)]) == 2
    assert "rig.json.cameras: expected a non-empty list" in capsys.readouterr().err


def test_config_prints_resolved_yaml_and_rejects_unknown_keys(capsys, tmp_path):
    assert main(["config", "--config", "synthetic-demo", "--set", "seed=3", "--out", str(tmp_path)]) == 0
    assert "seed: 3" in capsys.readouterr().out
    assert load_config(tmp_path / "config.yaml").seed == 3
    assert main(["config", "--set", "data.nope=1"]) == 2
    assert "data.nope: unknown key" in capsys.readouterr().err


def test_demo_writes_config_and_picture(capsys, tmp_path):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--set", "data.rig=cam2bev-1_FRLR"]) == 0
    text = capsys.readouterr().out
    assert "cam2bev-1_FRLR: 4 cameras" in text and "BEV grid     200 x 400" in text
    assert load_config(out / "config.yaml").data.rig == "cam2bev-1_FRLR"
    assert (out / "camera_planes.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "synthetic_sample.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bench_model_reports_parameters_macs_and_times(capsys, tmp_path):
    out = tmp_path / "bench.json"
    args = ["bench", "model", "--config", "tiny-cpu", "--repeats", "1", "--warmup", "0", "--json", str(out)]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "gv.fc2" in text and "total (trainable)" in text and "training step median" in text
    import json

    figures = json.loads(out.read_text())
    assert figures["total_parameters"] > 1e6 and figures["macs"] > 1e9 and figures["forward_s"] > 0
