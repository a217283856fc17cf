"""Every nuScenes start-up check, triggered on a damaged copy of the export, with its message."""

import json
import shutil

import pytest

from bimapper.config import load_config
from bimapper.errors import DatasetError
from bimapper.nuscenes import NuScenesMapSource
from bimapper.nuscenes.dataset import NuScenesDataset


@pytest.fixture
def copy(export_root, tmp_path):
    root = tmp_path / "nusc"
    shutil.copytree(export_root, root)
    return root


def _dataset(root, *extra, split="train"):
    cfg = load_config(
        "synthetic-demo",
        [
            "data.dataset=nuscenes",
            f"data.root={root}",
            "data.nuscenes.version=v1.0-mini",
            "data.nuscenes.splits={train: mini_train, val: mini_val, test: mini_val}",
            *extra,
        ],
    )
    return NuScenesDataset(cfg, split)


def test_dataroot_missing(tmp_path):
    with pytest.raises(DatasetError, match=r"dataroot .*nowhere does not exist \(data.root\)"):
        _dataset(tmp_path / "nowhere")


def test_version_folder_missing_names_the_folders_found(copy):
    with pytest.raises(DatasetError, match=r"v1.0-trainval is missing .*version folders found: v1.0-mini"):
        _dataset(copy, "data.nuscenes.version=v1.0-trainval", "data.nuscenes.splits={train: train}")


def test_map_expansion_missing(copy):
    shutil.rmtree(copy / "maps" / "expansion")
    with pytest.raises(DatasetError, match=r"map expansion .*expansion/singapore-onenorth.json is missing.*download"):
        _dataset(copy)


def test_map_expansion_in_the_wrong_folder(copy):
    (copy / "maps" / "expansion" / "singapore-onenorth.json").rename(copy / "maps" / "singapore-onenorth.json")
    with pytest.raises(DatasetError, match=r"maps/singapore-onenorth.json is in the wrong folder.*maps/expansion"):
        _dataset(copy)


def test_map_expansion_below_1_3(copy):
    path = copy / "maps" / "expansion" / "singapore-onenorth.json"
    data = json.loads(path.read_text())
    data["version"] = "1.2"
    path.write_text(json.dumps(data))
    with pytest.raises(DatasetError, match=r"singapore-onenorth.json is version 1.2; the devkit needs v1.3"):
        _dataset(copy)
    with pytest.raises(DatasetError, match=r"version 1.2"):
        NuScenesMapSource(copy, "singapore-onenorth")  # the map source checks too


def test_missing_image_is_named_at_start_up(copy):
    victim = sorted((copy / "samples" / "CAM_BACK").glob("*.jpg"))[0]
    victim.unlink()
    with pytest.raises(DatasetError, match=rf"1 camera image\(s\) missing, first .*{victim.name}"):
        _dataset(copy)
    ds = _dataset(copy, "data.nuscenes.check_files=false")  # or per sample, when the check is off
    with pytest.raises(DatasetError, match=rf"image .*{victim.name} is missing"):
        ds[0]


def test_corrupt_image_is_named(copy):
    victim = sorted((copy / "samples" / "CAM_FRONT").glob("*.jpg"))[0]
    victim.write_bytes(b"not a jpeg")
    with pytest.raises(DatasetError, match=rf"{victim.name} is not a readable image"):
        _dataset(copy)[0]


def test_truncated_jpeg_is_named_not_used(copy):
    victim = sorted((copy / "samples" / "CAM_FRONT").glob("*.jpg"))[0]
    data = victim.read_bytes()
    victim.write_bytes(data[: len(data) // 2])  # OpenCV decodes this with a grey lower half
    with pytest.raises(DatasetError, match=rf"nuScenes image .*{victim.name} is a truncated JPEG"):
        _dataset(copy)[0]


@pytest.mark.parametrize("table", ["sample.json", "log.json"])
def test_a_truncated_devkit_table_is_named(copy, table):
    path = copy / "v1.0-mini" / table
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    with pytest.raises(DatasetError, match=rf"nuScenes table {path} is not valid JSON \(truncated or edited\?.*re-run"):
        _dataset(copy)


@pytest.mark.parametrize(
    ("splits", "message"),
    [
        ("{train: nonsense}", r"data.nuscenes.splits: keys are train / val / test, values devkit splits"),
        ("{train: train}", r"split 'train' is not part of version 'v1.0-mini'; it needs v1.0-trainval"),
    ],
)
def test_unknown_or_mismatched_split(copy, splits, message):
    with pytest.raises(Exception, match=message):
        _dataset(copy, f"data.nuscenes.splits={splits}")


def test_split_without_config_entry(copy):
    with pytest.raises(Exception, match=r"data.nuscenes.splits: no entry for split 'test'"):
        _dataset(copy, "data.nuscenes.splits={train: mini_train}", split="test")
