import numpy as np
import pytest
import torch

from bimapper.data import collate, to_device, validate
from bimapper.errors import BatchError

N, H, W, C, Y, X, XC, ZC = 6, 16, 44, 4, 8, 16, 4, 11


def _sample(i: int = 0, **changes):
    s = {
        "images": torch.zeros(N, 3, H, W, dtype=torch.uint8),
        "intrinsics": torch.eye(3).expand(N, 3, 3).clone(),
        "ego_T_cam": torch.eye(4).expand(N, 4, 4).clone(),
        "ego_pose": torch.eye(4),
        "bev_gt": torch.zeros(C, Y, X),
        "bev_valid": torch.ones(Y, X, dtype=torch.bool),
        "camplane_gt": torch.zeros(N, C, XC, ZC),
        "camplane_valid": torch.ones(N, XC, ZC, dtype=torch.bool),
        "meta": {
            "sample_token": f"s{i}",
            "map_id": "town-0",
            "camera_names": [f"c{j}" for j in range(N)],
            "dataset": "synthetic",
        },
    }
    s.update(changes)
    return {k: v for k, v in s.items() if v is not None}


def test_collate_stacks_and_lists_meta():
    batch = collate([_sample(0), _sample(1)])
    assert batch["images"].shape == (2, N, 3, H, W) and batch["images"].dtype == torch.uint8
    assert batch["camplane_gt"].shape == (2, N, C, XC, ZC)
    assert [m["sample_token"] for m in batch["meta"]] == ["s0", "s1"]
    sizes = validate(batch)
    assert sizes == {"B": 2, "N": N, "H": H, "W": W, "C": C, "Y": Y, "X": X, "Xc": XC, "Zc": ZC}


def test_numpy_arrays_are_accepted():
    s = _sample(ego_pose=np.eye(4, dtype=np.float32))
    assert collate([s])["ego_pose"].shape == (1, 4, 4)


def test_minimal_sample_without_targets_is_valid():
    s = _sample(bev_gt=None, bev_valid=None, camplane_gt=None, camplane_valid=None)
    assert validate(collate([s]))["N"] == N


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"images": torch.zeros(N, 3, H, W)}, r"'images': expected dtype uint8"),
        ({"intrinsics": torch.eye(3).expand(5, 3, 3)}, r"'intrinsics': axis N is 5 but 6 elsewhere"),
        ({"ego_pose": torch.eye(3)}, r"'ego_pose': axis 4 is 3"),
        ({"bev_valid": None}, r"'bev_gt' and 'bev_valid' come together"),
        ({"camplane_gt": torch.zeros(N, 3, XC, ZC)}, r"'camplane_gt': axis C is 3 but 4"),
        ({"intrinsics": None}, r"missing required batch key 'intrinsics'"),
        ({"lidar": torch.zeros(3)}, r"unknown batch key\(s\) \['lidar'\]"),
        ({"meta": {"sample_token": "x"}}, r"'meta': missing key\(s\) \['map_id', 'camera_names', 'dataset'\]"),
    ],
)
def test_schema_violations_name_the_key(changes, message):
    with pytest.raises(BatchError, match=message):
        validate(_sample(**changes), batched=False)


def test_collate_rejects_mismatched_samples():
    with pytest.raises(BatchError, match="sample 1 has keys"):
        collate([_sample(0), _sample(1, bev_gt=None, bev_valid=None)])
    with pytest.raises(BatchError, match="cannot stack 'images'"):
        collate([_sample(0), _sample(1, images=torch.zeros(N, 3, H, W + 1, dtype=torch.uint8))])
    with pytest.raises(BatchError, match="3 camera names for N = 6"):
        collate(
            [_sample(0, meta={"sample_token": "a", "map_id": "m", "camera_names": ["a", "b", "c"], "dataset": "d"})]
        )


def test_to_device_keeps_meta():
    batch = to_device(collate([_sample(0)]), "cpu")
    assert batch["meta"][0]["map_id"] == "town-0" and batch["ego_pose"].device.type == "cpu"
