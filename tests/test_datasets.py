"""The dataset registry: what it holds, the protocol every adapter offers, and the class-set check."""

import pytest
import torch

from bimapper.config import load_config
from bimapper.data.protocol import BEVDataset
from bimapper.engine.datasets import DATASETS, dataset_spec, open_dataset
from bimapper.errors import ConfigError

SMALL = ["data.synthetic.scenes={train: 1, val: 1, test: 1}", "data.synthetic.frames=1"]


def test_registry_names_the_protocol_and_label_source_of_each_dataset():
    specs = {n: DATASETS.get(n) for n in DATASETS}
    assert {n: (s.protocol, s.provides_targets) for n, s in specs.items()} == {
        "cam2bev": ("cam2bev", True),
        "nuscenes": ("hdmapnet", False),
        "synthetic": ("hdmapnet", False),
    }


def test_synthetic_split_offers_the_protocol_in_tensors():
    ds = open_dataset(load_config("tiny-cpu", SMALL), "val")
    assert isinstance(ds, BEVDataset)
    geometry, sample = ds.sample_geometry(0), ds[0]
    assert "images" not in geometry and sample["images"].shape == (6, 3, 64, 192)
    for key in ("intrinsics", "ego_T_cam", "ego_pose"):
        assert isinstance(geometry[key], torch.Tensor) and torch.equal(geometry[key], sample[key])


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["data.classes=cam2bev"], r"'cam2bev' is a cam2bev class set; dataset 'synthetic' has hdmapnet labels"),
        (["data.dataset=cam2bev"], r"'nuscenes-map' is a hdmapnet class set; dataset 'cam2bev' has cam2bev labels"),
    ],
)
def test_a_class_set_of_another_protocol_is_refused(overrides, message):
    with pytest.raises(ConfigError, match=message):
        dataset_spec(load_config("tiny-cpu", overrides))
