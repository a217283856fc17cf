"""Names that become paths are checked where they enter, and no writer puts a file outside its folder
(docs/RELIABILITY.md, "Names that become paths")."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bimapper.cli import main
from bimapper.errors import BimapperError, ConfigError, DatasetError, RigError
from bimapper.files import check_name, inside
from bimapper.rigs import load_rig

BAD_NAMES = ["../../../../ESCAPED_CAM", "/some/where/CAM", "CAM_/../../../X", "a\\b", "..", "CAM\nFRONT", "", "x\x00"]


@pytest.mark.parametrize("name", BAD_NAMES)
def test_unsafe_names_are_refused_naming_what_they_are(name):
    with pytest.raises(ConfigError, match=r"^camera name: .*(path separator|'\.\.'|control|non-empty)"):
        check_name(name, "camera name", ConfigError)


def test_plain_names_pass_and_escaping_targets_are_refused(tmp_path):
    for name in ("CAM_FRONT", "front", "synth-s0-val-t0", "bimapper_rand.aug", "CAM FRONT"):
        assert check_name(name, "name") == name
    assert inside(tmp_path, "a/b.png") == (tmp_path / "a" / "b.png").resolve()
    for escaping in ("../x.png", "/etc/x.png", "a/../../x.png"):
        with pytest.raises(BimapperError, match="would be written outside"):
            inside(tmp_path, escaping)


def _rig_file(tmp_path, camera_name: str, rig_name: str = "mine"):
    data = load_rig("nuscenes-n015").to_dict()
    data["name"] = rig_name
    data["cameras"][1]["name"] = camera_name
    path = tmp_path / "rig.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("camera", ["../../../../ESCAPED_CAM", "/some/where/CAM"])
def test_synth_with_an_escaping_camera_name_writes_nothing(tmp_path, capsys, camera):
    out = tmp_path / "a" / "b" / "c" / "d" / "out"
    rig = _rig_file(tmp_path, camera)
    args = ["synth", "--split", "val", "--scenes", "1", "--frames", "1", "--size", "64x176", "--out", str(out)]
    assert main([*args, "--rig", str(rig), "--set", "data.synthetic.towns={val: 1}"]) == 2
    err = capsys.readouterr().err
    assert f"{rig}: cameras[1]" in err and "path separator" in err
    assert not list(tmp_path.rglob("ESCAPED_CAM*")) and not out.exists()


def test_a_rig_name_with_a_path_is_refused(tmp_path):
    with pytest.raises(RigError, match=r"rig.json.name: '\.\./up' contains a path separator"):
        load_rig(_rig_file(tmp_path, "CAM_FRONT", "../up"))


def test_export_nuscenes_with_an_escaping_channel_writes_nothing_outside(tmp_path, capsys):
    root = tmp_path / "deep" / "er" / "dataroot"
    rig = _rig_file(tmp_path, "CAM_/../../../X")
    args = ["export-nuscenes", "--out", str(root), "--train-scenes", "1", "--val-scenes", "1", "--frames", "1"]
    assert main([*args, "--set", f"data.rig={rig}"]) == 2
    assert "path separator" in capsys.readouterr().err
    assert not (tmp_path / "X").exists() and not (tmp_path / "deep" / "X").exists() and not root.exists()


def test_the_sample_writer_refuses_a_camera_name_that_escapes(tmp_path):
    from bimapper.synthetic.dataset import write_sample

    sample = {
        "images": np.zeros((1, 3, 4, 4), np.uint8),
        "intrinsics": np.eye(3)[None],
        "ego_T_cam": np.eye(4)[None],
        "ego_pose": np.eye(4),
        "meta": {"split": "val", "scene": 0, "frame": 0, "camera_names": ["../../../ESCAPED"]},
    }
    with pytest.raises(BimapperError, match="path separator"):
        write_sample(tmp_path / "cache", sample)
    assert not list(tmp_path.rglob("ESCAPED*"))


def test_experiment_and_variant_names_that_escape_are_refused(tmp_path):
    from bimapper.experiments import load_experiment

    for top, variant, message in (
        ("name: ../../elsewhere\n", "ok", r"bad\.yaml\.name .*: '\.\./\.\./elsewhere' contains a path separator"),
        ("", "..", r"variants\[0\]\.name: letters, digits and -_\. only, no '\.\.'"),
        ("", "a/b", r"variants\[0\]\.name: letters, digits"),
    ):
        path = tmp_path / "bad.yaml"
        path.write_text(f"{top}base: tiny-cpu\nvariants:\n  - name: '{variant}'\n")
        with pytest.raises(ConfigError, match=message):
            load_experiment(path)


def test_a_record_path_outside_the_results_folder_is_refused(tmp_path):
    from bimapper.experiments.runner import record_path
    from bimapper.experiments.spec import Experiment, Variant

    exp = Experiment("../../x", ("tiny-cpu",), (0,), (Variant("a"),))  # built by hand, bypassing the file checks
    with pytest.raises(BimapperError, match="would be written outside"):
        record_path(tmp_path / "results", exp, "a", 0)


@pytest.mark.parametrize("slots", ["CAM_FRONT=../x", "../CAM=front", "CAM_FRONT=/abs/x"])
def test_slot_names_that_escape_are_refused(slots):
    from bimapper.deploy import parse_slot_map

    with pytest.raises(ConfigError, match=r"--slots: .*(path separator|'\.\.')"):
        parse_slot_map(slots)


def test_a_nuscenes_version_with_a_path_is_refused(tmp_path):
    from bimapper.nuscenes.checks import check_dataroot

    with pytest.raises(DatasetError, match=r"data\.nuscenes\.version .*'\.\./v1\.0-mini' contains a path separator"):
        check_dataroot(tmp_path, "../v1.0-mini")
