import numpy as np
import pytest
import torch
from shapely.geometry import Point
from torch.utils.data import DataLoader

from bimapper.cli import main
from bimapper.config import load_config
from bimapper.data import collate, validate
from bimapper.errors import ConfigError
from bimapper.synthetic.dataset import SyntheticDataset, read_sample, render_sample, synthetic_map

SMALL = [
    "data.image_size_hw=[64, 176]",
    "data.synthetic.scenes={train: 2, val: 1}",
    "data.synthetic.frames=3",
    "data.synthetic.towns={train: 2, val: 1}",
]


@pytest.fixture(scope="module")
def cfg():
    return load_config(None, SMALL)


def test_samples_follow_the_batch_schema(cfg):
    ds = SyntheticDataset(cfg, "train")
    assert len(ds) == 6
    batch = collate([ds[0], ds[4]])
    sizes = validate(batch)
    assert sizes["N"] == 6 and (sizes["H"], sizes["W"]) == (64, 176)
    meta = batch["meta"][1]
    assert meta["map_id"] == "synth-s0-train-t1" and meta["scene"] == 1 and meta["frame"] == 1
    assert synthetic_map(meta["map_id"]).map_id == meta["map_id"]


def test_scene_drives_on_the_road_with_jittered_calibration_and_body_motion(cfg):
    ds = SyntheticDataset(cfg, "train")
    poses = np.stack([ds[i]["ego_pose"].numpy() for i in range(3)])
    from bimapper.synthetic.dataset import cached_town

    town = cached_town(0, "train", 0)
    assert all(town.road_area.contains(Point(p[0, 3], p[1, 3])) for p in poses)
    steps = np.linalg.norm(np.diff(poses[:, :2, 3], axis=0), axis=1)
    assert (steps > 2.0).all() and (steps < 6.0).all()  # 4-12 m/s at 2 Hz
    assert np.abs(poses[:, 2, :3]).max() > 1e-4  # body pitch / roll are in the pose ...
    base = load_config(None, SMALL + ["data.synthetic.calibration_jitter=false"])
    plain = SyntheticDataset(base, "train")[0]["ego_T_cam"]
    jittered = ds[0]["ego_T_cam"]
    assert not torch.allclose(plain, jittered)  # ... and the calibration jitter is in ego_T_cam
    assert not torch.allclose(jittered, ds[3]["ego_T_cam"])  # another scene, another jitter


def test_deterministic_across_runs_and_worker_processes(cfg):
    ds = SyntheticDataset(cfg, "train")
    direct = [ds[i]["images"] for i in range(len(ds))]
    loader = DataLoader(ds, batch_size=2, num_workers=2, collate_fn=collate)
    loaded = torch.cat([b["images"] for b in loader])
    assert all(torch.equal(a, b) for a, b in zip(direct, loaded, strict=True))
    again = render_sample(cfg, "train", 1, 2)["images"]
    assert np.array_equal(again, direct[5].numpy())
    val = SyntheticDataset(cfg, "val")[0]
    assert val["meta"]["map_id"].startswith("synth-s0-val-")


def test_synth_command_writes_a_resumable_lossless_cache(cfg, tmp_path, capsys):
    args = ["synth", "--split", "val", "--scenes", "1", "--frames", "2", "--size", "64x176", "--out", str(tmp_path)]
    assert main(args + ["--set", "data.synthetic.towns={val: 1}"]) == 0
    assert "2 samples rendered, 0 already there" in capsys.readouterr().out
    assert (tmp_path / "dataset.json").is_file() and (tmp_path / "config.yaml").is_file()
    assert (tmp_path / "maps" / "synth-s0-val-t0.json").is_file()
    assert (tmp_path / "val" / "0000" / "001" / "CAM_FRONT.png").is_file()
    assert main(args + ["--set", "data.synthetic.towns={val: 1}"]) == 0
    assert "0 samples rendered, 2 already there" in capsys.readouterr().out
    cached = read_sample(tmp_path, "val", 0, 1)
    fresh = render_sample(
        load_config(None, ["data.image_size_hw=[64, 176]", "data.synthetic.frames=2", "data.synthetic.towns={val: 1}"]),
        "val",
        0,
        1,
    )
    for key in ("images", "intrinsics", "ego_T_cam", "ego_pose"):
        assert np.array_equal(cached[key], fresh[key]), key
    same = ["data.image_size_hw=[64, 176]", "data.synthetic.frames=2", "data.synthetic.towns={val: 1}"]
    from_cache = SyntheticDataset(load_config(None, same + [f"data.synthetic.cache={tmp_path}"]), "val")[1]
    assert torch.equal(from_cache["images"], torch.from_numpy(fresh["images"]))


def test_synth_renders_a_truncated_sample_again(tmp_path, capsys):
    from bimapper.errors import BimapperError

    args = ["synth", "--split", "val", "--scenes", "1", "--frames", "2", "--size", "64x176", "--out", str(tmp_path)]
    args += ["--set", "data.synthetic.towns={val: 1}"]
    assert main(args) == 0
    good = read_sample(tmp_path, "val", 0, 1)["images"]
    png = tmp_path / "val" / "0000" / "001" / "CAM_BACK.png"
    png.write_bytes(png.read_bytes()[:-200])  # cut short, as by a kill or a full disk
    with pytest.raises(BimapperError, match=rf"{png} is a truncated PNG .*re-run `bimapper synth`"):
        read_sample(tmp_path, "val", 0, 1)
    capsys.readouterr()
    assert main(args) == 0
    assert "1 samples rendered, 1 already there" in capsys.readouterr().out  # the repair advice is true
    assert np.array_equal(read_sample(tmp_path, "val", 0, 1)["images"], good)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ("data.rig=cam2bev-1_FRLR", r"rig: cache rig 'nuscenes-n015' \(6 cameras\), config rig 'cam2bev-1_FRLR'"),
        ("seed=1", r"seed: cache 0, config 1"),
        ("data.image_size_hw=[64, 192]", r"image_size_hw: cache \[64, 176\], config \[64, 192\]"),
        ("data.synthetic.calibration_jitter=false", r"calibration_jitter: cache true, config false"),
        ("data.synthetic.frames=3", r"frames: cache 2, config 3"),
    ],
)
def test_a_cache_of_other_render_settings_is_refused(tmp_path, capsys, change, message):
    same = ["data.image_size_hw=[64, 176]", "data.synthetic.frames=2", "data.synthetic.towns={val: 1}"]
    args = ["synth", "--split", "val", "--scenes", "1", "--frames", "2", "--size", "64x176", "--out", str(tmp_path)]
    assert main(args + ["--set", "data.synthetic.towns={val: 1}"]) == 0
    with pytest.raises(ConfigError, match=r"holds 'val' samples rendered with other settings \(.*" + message):
        SyntheticDataset(load_config(None, same + [change, f"data.synthetic.cache={tmp_path}"]), "val")
    if not change.startswith(("data.synthetic.frames", "data.image_size_hw")):  # (synth's --frames / --size win)
        capsys.readouterr()
        assert main(args + ["--set", "data.synthetic.towns={val: 1}", "--set", change]) == 2  # synth refuses too
        assert "rendered with other settings" in capsys.readouterr().err
    SyntheticDataset(
        load_config(None, same + ["data.synthetic.scenes={val: 3}", f"data.synthetic.cache={tmp_path}"]), "val"
    )


def test_ipm_source_images(cfg):
    hi = load_config(None, SMALL + ["data.synthetic.ipm_size_hw=[128, 352]"])
    s = render_sample(hi, "train", 0, 0)
    assert (
        s["images_ipm"].shape == (6, 3, 128, 352) and s["intrinsics_ipm"][1, 0, 0] > 2 * s["intrinsics"][1, 0, 0] * 0.99
    )


def test_rig_randomization_draws_one_rig_per_training_scene_within_its_ranges(cfg):
    """Each training scene's cameras are the base rig changed by one draw (the same height change for
    every camera, a focal scale in range); the samples carry that calibration; held-out towns and the
    route / poses / jitter stay those of the nominal world; the cache settings record the ranges."""
    from bimapper.config import with_overrides
    from bimapper.synthetic.cache_info import render_settings
    from bimapper.synthetic.dataset import sample_geometry, scene_of

    on = with_overrides(cfg, ["data.synthetic.rig_randomization.enabled=true"])
    heights, scales = [], []
    for scene in range(2):
        nominal, drawn = scene_of(cfg, "train", scene), scene_of(on, "train", scene)
        np.testing.assert_array_equal(nominal.poses, drawn.poses)
        dz = [
            b.ego_T_cam[2, 3] - a.ego_T_cam[2, 3] for a, b in zip(nominal.rig.cameras, drawn.rig.cameras, strict=True)
        ]
        assert np.ptp(dz) < 1e-12 and -0.3 <= dz[0] <= 0.5
        heights.append(dz[0])
        scales.append(drawn.rig.cameras[1].intrinsics[0, 0] / nominal.rig.cameras[1].intrinsics[0, 0])
        geometry = sample_geometry(on, "train", scene, 0)
        np.testing.assert_allclose(geometry["ego_T_cam"], drawn.rig.ego_T_cam().numpy())
    assert all(0.8 <= s <= 1.25 for s in scales) and abs(heights[0] - heights[1]) > 1e-3  # one draw per scene
    for a, b in zip(scene_of(cfg, "val", 0).rig.cameras, scene_of(on, "val", 0).rig.cameras, strict=True):
        np.testing.assert_array_equal(a.ego_T_cam, b.ego_T_cam)  # held-out towns keep the nominal rig
    assert "rig_randomization" in render_settings(on, "train") and "rig_randomization" not in render_settings(on, "val")
    assert "rig_randomization" not in render_settings(cfg, "train")
    with pytest.raises(ConfigError, match="rig_randomization.height_m"):
        with_overrides(cfg, ["data.synthetic.rig_randomization.height_m=[0.5, -0.5]"])


def _flip_bits(data: bytes) -> bytes:
    mid = len(data) // 2
    return data[:mid] + bytes(b ^ 0xFF for b in data[mid : mid + 16]) + data[mid + 16 :]


def _wrong_size(data: bytes) -> bytes:
    import cv2

    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    return cv2.imencode(".png", cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2)))[1].tobytes()


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda data: b"", r"is empty \(0 bytes\)"),
        (_flip_bits, r"is not a readable image \(corrupt\?\)"),
        (_wrong_size, r"is 88 x 32 px, the cache's settings say 176 x 64"),
    ],
    ids=["zero-byte", "bit-flipped", "wrong-size"],
)
def test_synth_renders_again_every_sample_the_dataset_refuses(tmp_path, capsys, damage, message):
    from bimapper.errors import BimapperError

    args = ["synth", "--split", "val", "--scenes", "1", "--frames", "2", "--size", "64x176", "--out", str(tmp_path)]
    args += ["--set", "data.synthetic.towns={val: 1}"]
    assert main(args) == 0
    cfg = load_config(
        None,
        [
            "data.image_size_hw=[64, 176]",
            "data.synthetic.scenes={val: 1}",
            "data.synthetic.frames=2",
            "data.synthetic.towns={val: 1}",
            f"data.synthetic.cache={tmp_path}",
        ],
    )
    good = SyntheticDataset(cfg, "val")[1]["images"]
    png = tmp_path / "val" / "0000" / "001" / "CAM_FRONT_LEFT.png"
    png.write_bytes(damage(png.read_bytes()))
    with pytest.raises(BimapperError, match=rf"{png} {message}.*re-run `bimapper synth`"):
        SyntheticDataset(cfg, "val")[1]  # an error naming the file, whose advice ...
    capsys.readouterr()
    assert main(args) == 0
    assert "1 samples rendered, 1 already there" in capsys.readouterr().out  # ... is true: synth repairs it
    assert torch.equal(SyntheticDataset(cfg, "val")[1]["images"], good)


def test_a_truncated_cache_record_is_an_error_naming_it(tmp_path, capsys):
    args = ["synth", "--split", "val", "--scenes", "1", "--frames", "1", "--size", "64x176", "--out", str(tmp_path)]
    args += ["--set", "data.synthetic.towns={val: 1}"]
    assert main(args) == 0
    info = tmp_path / "dataset.json"
    info.write_text(info.read_text()[:40])
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"render-cache record {info} is not valid JSON" in err and "Traceback" not in err
    assert "delete the cache folder" in err


def test_a_cache_of_an_older_renderer_is_refused_once_the_version_is_bumped(tmp_path, monkeypatch):
    import bimapper.experiments.runner as runner
    import bimapper.synthetic.cache_info as cache_info
    from bimapper.synthetic.cache_info import render_settings

    cfg = load_config(None, ["data.synthetic.towns={val: 1}"])
    args = ["synth", "--split", "val", "--scenes", "1", "--frames", "1", "--size", "64x176", "--out", str(tmp_path)]
    assert main(args + ["--set", "data.synthetic.towns={val: 1}"]) == 0
    assert "renderer" not in render_settings(cfg, "val")  # version 1: today's caches and records stay valid
    key = runner._render_key(load_config(None))
    monkeypatch.setattr(cache_info, "RENDER_VERSION", 2)
    assert render_settings(cfg, "val")["renderer"] == 2
    assert runner._render_key(load_config(None)) != key  # the experiments render into a new cache folder
    with pytest.raises(ConfigError, match=r"renderer: cache null, config 2"):
        SyntheticDataset(
            load_config(
                None,
                ["data.image_size_hw=[64, 176]", "data.synthetic.frames=1", "data.synthetic.towns={val: 1}"]
                + [f"data.synthetic.cache={tmp_path}"],
            ),
            "val",
        )
