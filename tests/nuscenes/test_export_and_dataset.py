"""The nuScenes path end to end through the real devkit, on a synthetic world exported in the
nuScenes format: devkit loading, images, calibration and ground truth equal to the synthetic
dataset's, the map source contract, training and evaluation with the nuScenes configs."""

import json

import numpy as np
import pytest
import torch

from bimapper.cli import main
from bimapper.config import load_config
from bimapper.data.protocol import BEVDataset
from bimapper.engine.data import make_dataset
from bimapper.maps.contract import MapSourceContract
from bimapper.nuscenes import NuScenesMapSource
from bimapper.nuscenes.dataset import NuScenesDataset
from bimapper.synthetic.dataset import SyntheticDataset

from ..table_rows import ROWS
from .conftest import SYNTH


def test_devkit_loads_the_export(export_root):
    from nuscenes.map_expansion.map_api import NuScenesMap
    from nuscenes.nuscenes import NuScenes
    from nuscenes.utils.splits import create_splits_scenes

    nusc = NuScenes(version="v1.0-mini", dataroot=str(export_root), verbose=False)
    splits = create_splits_scenes()
    names = [s["name"] for s in nusc.scene]
    assert names == ["scene-0061", "scene-0103"]
    assert names[0] in splits["mini_train"] and names[1] in splits["mini_val"]
    assert len(nusc.sample) == 4 and len(nusc.sample_data) == 4 * 7
    sample = nusc.get("sample", nusc.scene[0]["first_sample_token"])
    assert sorted(sample["data"]) == sorted(
        ["CAM_FRONT_LEFT", "CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_BACK_LEFT", "CAM_BACK", "CAM_BACK_RIGHT", "LIDAR_TOP"]
    )
    cam = nusc.get("sample_data", sample["data"]["CAM_FRONT"])
    assert (cam["width"], cam["height"]) == (1600, 900) and cam["filename"].startswith("samples/CAM_FRONT/")
    assert (export_root / cam["filename"]).is_file() and cam["next"] != ""
    info = json.loads((export_root / "bimapper_export.json").read_text())
    for location in info["towns"]:
        m = NuScenesMap(dataroot=str(export_root), map_name=location)
        assert m.version == "1.3" and len(m.lane) > 0 and len(m.road_divider) > 0
        assert nusc.get("log", nusc.scene[0]["log_token"])["location"] in info["towns"]


@pytest.mark.parametrize("split", ["train", "val"])
def test_images_and_calibration_equal_the_synthetic_dataset(export_root, nusc_overrides, split):
    full = ["data.image_size_hw=[900,1600]"]  # the export's native size: the images differ by JPEG error only
    nu = NuScenesDataset(load_config("synthetic-demo", nusc_overrides + full), split)
    syn = SyntheticDataset(load_config("synthetic-demo", SYNTH + full), split)
    assert len(nu) == len(syn) == 2 and isinstance(nu, BEVDataset)
    offset = torch.tensor(json.loads((export_root / "bimapper_export.json").read_text())["offset"], dtype=torch.float64)
    a, b = nu[1], syn[1]
    assert a["images"].shape == b["images"].shape == (6, 3, 900, 1600) and a["images"].dtype == torch.uint8
    assert (a["images"].float() - b["images"].float()).abs().mean() < 3.0
    torch.testing.assert_close(a["intrinsics"], b["intrinsics"], atol=1e-6, rtol=0)
    torch.testing.assert_close(a["ego_T_cam"], b["ego_T_cam"], atol=1e-6, rtol=0)
    pose = a["ego_pose"].clone()
    pose[:3, 3] -= offset
    torch.testing.assert_close(pose, b["ego_pose"], atol=1e-6, rtol=0)
    assert a["meta"]["camera_names"] == b["meta"]["camera_names"]


def test_model_size_images_have_rescaled_k(nusc_overrides):
    nu = NuScenesDataset(load_config("synthetic-demo", nusc_overrides + ["data.image_size_hw=[128,352]"]), "train")
    syn = SyntheticDataset(load_config("synthetic-demo", SYNTH + ["data.image_size_hw=[128,352]"]), "train")
    a, b = nu[0], syn[0]
    assert a["images"].shape == (6, 3, 128, 352)
    # K follows the resize: c' = s (c + 0.5) - 0.5, the same as the synthetic rig resized to 128 x 352
    torch.testing.assert_close(a["intrinsics"], b["intrinsics"], atol=1e-5, rtol=0)


@pytest.mark.parametrize("split", ["train", "val"])
def test_ground_truth_equals_the_synthetic_dataset(nusc_overrides, split):
    nu = make_dataset(load_config("synthetic-demo", nusc_overrides), split)
    syn = make_dataset(load_config("synthetic-demo", SYNTH), split)
    for i in range(len(nu)):
        ga, gb = nu[i]["bev_gt"].bool().numpy(), syn[i]["bev_gt"].bool().numpy()
        for c in range(1, ga.shape[0]):
            union = (ga[c] | gb[c]).sum()
            iou = (ga[c] & gb[c]).sum() / union if union else 1.0
            assert iou >= 0.99, (split, i, c, iou)
        assert np.abs(nu[i]["camplane_gt"].numpy() - syn[i]["camplane_gt"].numpy()).max() < 0.01
    assert gb[1:].sum() > 0  # the frames do show map content


class TestNuScenesMapSource(MapSourceContract):
    @pytest.fixture(scope="class")
    @classmethod
    def map_source(cls, export_root):
        return NuScenesMapSource(export_root, "singapore-onenorth")


def test_paper_config_reads_the_export(export_root):
    cfg = load_config(
        "nuscenes-paper",
        [
            f"data.root={export_root}",
            "data.nuscenes.version=v1.0-mini",
            "data.nuscenes.splits={train: mini_train, val: mini_val, test: mini_val}",
        ],
    )
    ds = make_dataset(cfg, "val")
    sample = ds[0]
    assert sample["images"].shape == (6, 3, 128, 352) and sample["bev_gt"].shape == (4, 200, 400)
    assert sample["camplane_gt"].shape == (6, 4, 32, 88) and sample["meta"]["dataset"] == "nuscenes"
    # the LV stream's IPM source is the full-resolution image with its own (native) K, as the paper
    assert sample["images_ipm"].shape == (6, 3, 900, 1600)
    k_native = ds.dataset.records[0]["intrinsics"]
    np.testing.assert_allclose(sample["intrinsics_ipm"].numpy(), np.stack(k_native), rtol=1e-6)


def test_prepare_gt_train_and_eval_with_the_nuscenes_config(export_root, tmp_path, capsys):
    sets = ["--set", f"data.root={export_root}", "--set", f"gt.cache={tmp_path / 'gt'}"]
    sets += ["--set", "train.samples_per_epoch=2", "--set", "train.epochs=1", "--set", "train.num_workers=0"]
    for split in ("train", "val"):
        assert main(["prepare-gt", "--config", "nuscenes-mini", *sets, "--split", split]) == 0
    assert len(list((tmp_path / "gt").rglob("*.npz"))) == 4
    run = tmp_path / "run"
    assert main(["train", "--config", "nuscenes-mini", *sets, "--out", str(run)]) == 0
    assert (run / "checkpoints" / "last.ckpt").is_file()
    out = tmp_path / "eval"
    assert main(["eval", "--checkpoint", str(run / "checkpoints" / "last.ckpt"), "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["dataset"] == "nuscenes" and m["samples"] == 2 and len(m["iou"]) == 4
    assert all(0.0 <= v <= 1.0 for v in m["iou"])


def test_bench_loader_reports_its_figures(nusc_overrides, tmp_path, capsys):
    sets = sum([["--set", o] for o in nusc_overrides], [])
    out = tmp_path / "loader.json"
    assert main(["bench", "loader", "--config", "synthetic-demo", *sets, "--workers", "0", "--json", str(out)]) == 0
    f = json.loads(out.read_text())
    assert f["dataset"] == "nuscenes" and f["samples"] == 2 and f["cameras"] == 6 and f["workers"] == 0
    assert f["samples_per_s"] > 0 and f["gt_prepare_s"] > 0 and f["timed_samples"] == 9
    assert "samples/s" in capsys.readouterr().out


def test_export_command_writes_a_devkit_dataset_and_refuses_what_the_devkit_cannot_load(tmp_path, capsys):
    out = tmp_path / "one"
    sets = ["--set", "data.synthetic.towns={train: 1, val: 1, test: 1}"]
    args = ["export-nuscenes", "--config", "synthetic-demo", *sets, "--train-scenes", "1", "--val-scenes", "1"]
    assert main([*args, "--frames", "1", "--out", str(out)]) == 0
    assert "wrote 2 scenes (v1.0-mini)" in capsys.readouterr().out
    scenes = json.loads((out / "v1.0-mini" / "scene.json").read_text())
    assert [s["name"] for s in scenes] == ["scene-0061", "scene-0103"]  # a mini_train and a mini_val name
    assert len(list((out / "samples" / "CAM_FRONT").glob("*.jpg"))) == 2
    assert main([*args[:-4], "--train-scenes", "9", "--out", str(tmp_path / "nine")]) == 2
    assert "data.synthetic.scenes.train: 9 scenes, but nuScenes-mini has only 8" in capsys.readouterr().err
    assert not (tmp_path / "nine").exists()  # refused before anything is written


@pytest.mark.slow
@pytest.mark.parametrize("row", ROWS)
def test_every_table_row_trains_and_evaluates_on_the_export(row, export_root, tmp_path):
    sets = ["--set", f"data.root={export_root}", "--set", f"gt.cache={tmp_path / 'gt'}", "--set", "train.epochs=1"]
    sets += ["--set", "train.samples_per_epoch=2", "--set", "train.num_workers=0"]
    run = tmp_path / "run"
    assert main(["train", "--config", "nuscenes-mini", "--config", f"models/{row}", *sets, "--out", str(run)]) == 0
    out = tmp_path / "eval"
    assert main(["eval", "--checkpoint", str(run / "checkpoints" / "last.ckpt"), "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert (m["dataset"], m["model"], m["gv_kind"]) == ("nuscenes", *ROWS[row])
    assert m["samples"] == 2 and all(0.0 <= v <= 1.0 for v in m["iou"])


def test_the_export_streams_scene_by_scene_for_a_temporal_model(nusc_overrides):
    """nuScenes (here its export) gives its scenes to the streaming order, and a memory carried from
    one keyframe to the next changes the map (issue 36's data path, through the devkit)."""
    import torch

    from bimapper.config import load_config
    from bimapper.data.batch import collate
    from bimapper.engine.data import make_dataset, scene_lengths
    from bimapper.models import build_model

    cfg = load_config("tiny-cpu", [*nusc_overrides, "model.temporal.enabled=true", "gt.line_width=2"])
    assert scene_lengths(cfg, "train") == [2] and scene_lengths(cfg, "val") == [2]
    ds = make_dataset(cfg, "val")
    metas = [ds[i]["meta"] for i in range(2)]
    assert [m["frame"] for m in metas] == [0, 1] and metas[0]["scene"] == metas[1]["scene"]
    torch.manual_seed(0)
    model = build_model(cfg).eval()
    with torch.no_grad():
        first = model(collate([ds[0]]))
        carried = model(collate([ds[1]]), first["memory"])["bev_logits"]
        fresh = model(collate([ds[1]]))["bev_logits"]
    assert not torch.allclose(carried, fresh)


def test_the_export_trains_the_vector_heads(nusc_overrides, tmp_path):
    """nuScenes (its export, through the devkit) gives the heads their targets: instance ids and the
    direction bins of the map vectors; one training step with their losses is finite and reaches them."""
    import torch

    from bimapper.config import load_config
    from bimapper.data.batch import collate
    from bimapper.engine.data import make_dataset
    from bimapper.losses import BiMapperLoss
    from bimapper.models import build_model

    sets = [*nusc_overrides, "model.vector.enabled=true", "gt.line_width=2", f"gt.cache={tmp_path / 'gt'}"]
    cfg = load_config("tiny-cpu", sets)
    batch = collate([make_dataset(cfg, "train")[0]])
    on_line = batch["bev_direction"] > 0
    assert on_line.any() and torch.equal(on_line, batch["bev_gt"].argmax(1) > 0)  # a bin on every map cell
    assert torch.equal(batch["bev_instance"] > 0, on_line)
    torch.manual_seed(0)
    model = build_model(cfg)
    terms = BiMapperLoss(cfg)(model(batch), batch, 0)
    assert all(torch.isfinite(terms[k]) for k in ("direction", "embed_var", "embed_dist", "loss"))
    terms["loss"].backward()
    assert model.vector_heads.embed.head.weight.grad.abs().sum() > 0
    assert model.vector_heads.direction.head.weight.grad.abs().sum() > 0
    again = collate([make_dataset(cfg, "train")[0]])  # from the GT cache now: the same targets
    assert torch.equal(again["bev_direction"], batch["bev_direction"])
