import json
import math

import numpy as np
import pytest
import torch

from bimapper.errors import RigError
from bimapper.rigs import bundled_rigs, load_rig, rig_from_dict

NUSCENES_ORDER = ["CAM_FRONT_LEFT", "CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_BACK_LEFT", "CAM_BACK", "CAM_BACK_RIGHT"]


def test_bundled_rigs_load_in_paper_order(nuscenes_rig, cam2bev_rig):
    assert bundled_rigs() == ["cam2bev-1_FRLR", "nuscenes-n015"]
    assert list(nuscenes_rig.camera_names) == NUSCENES_ORDER
    assert nuscenes_rig.image_size_hw == (900, 1600)
    assert list(cam2bev_rig.camera_names) == ["front", "rear", "left", "right"]
    assert nuscenes_rig.ego_T_cam().shape == (6, 4, 4) and nuscenes_rig.intrinsics().shape == (6, 3, 3)


def test_nuscenes_front_camera_looks_forward(nuscenes_rig):
    axis = nuscenes_rig.ego_T_cam(torch.float64)[1, :3, 2]  # CAM_FRONT optical axis in ego
    angle = math.degrees(math.acos(axis[0].item() / axis.norm().item()))
    assert angle < 1.0
    # and it sits about 1.5 m above the ground, 1.7 m ahead of the rear axle
    assert abs(nuscenes_rig.cameras[1].ego_T_cam[2, 3] - 1.51) < 0.01
    assert abs(nuscenes_rig.cameras[1].ego_T_cam[0, 3] - 1.70) < 0.01


def test_quaternion_and_matrix_agree_in_the_nuscenes_file(nuscenes_rig):
    # the loader checks both forms; the left-front camera yaws ~55 degrees left
    assert abs(nuscenes_rig.cameras[0].optical_axis_yaw_deg - 55.16) < 0.01
    assert abs(nuscenes_rig.cameras[4].optical_axis_yaw_deg - 179.86) < 0.01


def test_resized_rig_updates_k_only(nuscenes_rig):
    small = nuscenes_rig.resized((128, 352))
    assert small.image_size_hw == (128, 352)
    k, k0 = small.cameras[1].intrinsics, nuscenes_rig.cameras[1].intrinsics
    assert math.isclose(k[0, 2], 0.22 * (k0[0, 2] + 0.5) - 0.5)
    assert np.array_equal(small.cameras[1].ego_T_cam, nuscenes_rig.cameras[1].ego_T_cam)


def test_user_rig_file_round_trips(tmp_path, cam2bev_rig):
    path = tmp_path / "my_rig.json"
    path.write_text(json.dumps(cam2bev_rig.to_dict()))
    rig = load_rig(path)
    assert rig.camera_names == cam2bev_rig.camera_names
    assert np.allclose(rig.ego_T_cam(), cam2bev_rig.ego_T_cam())


def _one_camera(**changes):
    cam = {
        "name": "cam0",
        "intrinsics": [[500, 0, 320], [0, 500, 240], [0, 0, 1]],
        "translation": [1.0, 0.0, 1.5],
        "ego_R_cam": [[0, 0, 1], [-1, 0, 0], [0, -1, 0]],
    }
    cam.update(changes)
    return {"name": "t", "image_size_hw": [480, 640], "cameras": [cam]}


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"intrinsics": [[500, 0, 320], [0, 500, 240]]}, r"cam0.*intrinsics: expected shape \(3, 3\)"),
        (
            {"intrinsics": [[500, 0, 320], [0, float("nan"), 240], [0, 0, 1]]},
            r"cam0.*intrinsics: values must be finite",
        ),
        ({"intrinsics": [[-5, 0, 320], [0, 500, 240], [0, 0, 1]]}, r"cam0.*fx, fy > 0"),
        ({"translation": [1.0, 2.0]}, r"cam0.*translation: expected shape \(3,\)"),
        ({"ego_R_cam": [[1, 0, 0], [0, 1, 0], [0, 0.5, 1]]}, r"cam0.*ego_R_cam: not a rotation"),
        ({"ego_R_cam": [[-1, 0, 0], [0, 1, 0], [0, 0, 1]]}, r"cam0.*ego_R_cam: not a rotation"),
        ({"rotation_wxyz": [0.5, 0.5, 0.5, 0.6]}, r"cam0.*not a unit quaternion"),
        ({"rotation_wxyz": [1.0, 0.0, 0.0, 0.0]}, r"cam0.*disagree"),
        ({"yaw_deg": 30.0}, r"cam0.*yaw_deg: states 30.0 deg"),
        ({"focal": 3}, r"cam0.*unknown field\(s\) \['focal'\]"),
        ({"yaw_deg": "left"}, r"cam0.*yaw_deg: expected a finite number of degrees, got 'left'"),
        ({"yaw_deg": float("nan")}, r"cam0.*yaw_deg: expected a finite number of degrees, got nan"),
    ],
)
def test_bad_camera_fields_name_camera_and_field(changes, message):
    with pytest.raises(RigError, match=message):
        rig_from_dict(_one_camera(**changes), source="my_rig.json")


def test_boolean_image_size_and_non_utf8_files_are_refused(tmp_path):
    with pytest.raises(RigError, match=r"image_size_hw: expected two positive integers \[H, W\], got \[True, True\]"):
        rig_from_dict({**_one_camera(), "image_size_hw": [True, True]})
    latin = tmp_path / "latin1.json"
    latin.write_bytes(json.dumps(_one_camera(name="Kamera vorn")).replace("vorn", "v\u00f6rn").encode("latin-1"))
    with pytest.raises(RigError, match=rf"{latin}: not UTF-8 text \(byte \d+\)"):
        load_rig(latin)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"intrinsics": [[5.0, 0, 320], [0, 5.0, 240], [0, 0, 1]]}, r"focal length \(5.0, 5.0\) px is far from"),
        ({"intrinsics": [[500, 0, 3200], [0, 500, 240], [0, 0, 1]]}, r"principal point \(3200.0, 240.0\) lies far"),
        ({"translation": [1000.0, 0.0, 1500.0]}, r"1802.8 m from the ego origin \(translation in metres\?\)"),
    ],
)
def test_implausible_calibration_is_a_warning_naming_the_camera(changes, message):
    from bimapper.rigs import CalibrationWarning

    with pytest.warns(CalibrationWarning, match=rf"my_rig.json: cameras\[0\] \(cam0\): implausible.*{message}"):
        rig = rig_from_dict(_one_camera(**changes), source="my_rig.json")
    assert rig.camera_names == ("cam0",)  # still usable: a warning, not an error


def test_missing_rotation_and_duplicates_and_file_errors(tmp_path):
    data = _one_camera()
    del data["cameras"][0]["ego_R_cam"]
    with pytest.raises(RigError, match="rotation_wxyz' or 'ego_R_cam"):
        rig_from_dict(data)
    data = _one_camera()
    data["cameras"].append(dict(data["cameras"][0]))
    with pytest.raises(RigError, match=r"duplicate camera name\(s\) \['cam0'\]"):
        rig_from_dict(data)
    with pytest.raises(RigError, match="image_size_hw"):
        rig_from_dict({**_one_camera(), "image_size_hw": [480]})
    bad = tmp_path / "broken.json"
    bad.write_text("{not json")
    with pytest.raises(RigError, match="broken.json: not valid JSON"):
        load_rig(bad)
    with pytest.raises(RigError, match="no-such-rig.*bundled: cam2bev-1_FRLR, nuscenes-n015"):
        load_rig("no-such-rig")


def test_the_front_camera_is_the_forward_one_of_any_rig():
    from bimapper.rigs import front_camera

    assert front_camera(load_rig("nuscenes-n015").camera_names) == 1  # CAM_FRONT_LEFT, CAM_FRONT, ...
    assert front_camera(["CAM_FRONT_LEFT", "CAM_FRONT_RIGHT", "CAM_BACK"]) == 0  # no forward one: the first
    assert front_camera(["left", "rear", "front", "right"]) == 2
