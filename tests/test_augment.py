"""Geometry-consistent augmentation: K follows the image resize / crop, a rotated ego frame rotates the
map targets exactly, and draws are a pure function of (seed, epoch, index)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from bimapper.config import load_config
from bimapper.data.augment import rotate_ego, scale_crop_images
from bimapper.engine.data import BiMapperData, make_dataset
from bimapper.engine.sampling import EpochSampler
from bimapper.errors import ConfigError
from bimapper.geometry import project

K = torch.tensor([[[200.0, 0.0, 95.5], [0.0, 200.0, 31.5], [0.0, 0.0, 1.0]]])


def _blob(u: float, v: float, h: int = 64, w: int = 192) -> torch.Tensor:
    rows, cols = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
    g = torch.exp(-((cols - u) ** 2 + (rows - v) ** 2) / (2 * 2.0**2))
    return (g * 255).round().to(torch.uint8).expand(1, 3, h, w).contiguous()


@pytest.mark.parametrize(("scale", "fx", "fy"), [(1.25, 0.3, 0.7), (0.8, 0.5, 0.2), (1.0, 0.0, 0.0)])
def test_image_scale_crop_keeps_a_point_where_the_new_k_projects_it(scale, fx, fy):
    point = torch.tensor([[[0.8, 0.2, 6.0]]])  # camera frame
    (u, v) = project(point, K)[0][0, 0].tolist()
    images, k = scale_crop_images(_blob(u, v), K, scale, fx, fy)
    (u2, v2) = project(point, k)[0][0, 0].tolist()
    row, col = divmod(int(images[0, 0].double().argmax()), images.shape[-1])
    assert abs(col - u2) <= 1.0 and abs(row - v2) <= 1.0, (row, col, u2, v2)
    assert images.shape == (1, 3, 64, 192) and images.dtype == torch.uint8
    assert k[0, 0, 0] == pytest.approx(200.0 * scale)


@pytest.fixture(scope="module")
def cfg(tmp_path_factory):
    return load_config(
        "tiny-cpu",
        [
            "data.synthetic.scenes={train: 1, val: 1, test: 1}",
            "data.synthetic.frames=2",
            "data.synthetic.towns={train: 1, val: 1, test: 1}",
            "gt.line_width=2",
            f"gt.cache={tmp_path_factory.mktemp('gt')}",
        ],
    )


def test_a_half_turn_of_the_ego_frame_turns_the_bev_targets_and_keeps_the_plane_targets(cfg):
    """The grid is symmetric about the ego origin, so 180 deg is both axes reversed; the cameras
    turn with the frame, so their plane targets stay the same."""
    from bimapper.engine.datasets import gt_provider, open_dataset

    raw, provider = open_dataset(cfg, "train")[0], gt_provider(cfg)
    plain = provider.attach(raw)
    turned = provider.attach(rotate_ego(raw, 180.0), use_cache=False)
    expected = plain["bev_gt"].flip(-1).flip(-2)
    for c in range(1, expected.shape[0]):  # equal up to a pixel of rasteriser rounding at exact half cells
        a, b = turned["bev_gt"][c] > 0, expected[c] > 0
        assert (a & b).sum() >= 0.99 * (a | b).sum()
    assert (turned["bev_gt"][1:] != 0).any()
    np.testing.assert_allclose(turned["camplane_gt"].numpy(), plain["camplane_gt"].numpy(), atol=2e-3)
    assert torch.equal(turned["images"], plain["images"])


def test_draws_are_a_function_of_seed_epoch_and_index(cfg):
    from bimapper.config import with_overrides

    on = with_overrides(
        cfg,
        ["data.augment.enabled=true", "data.augment.image_scale=[0.9, 1.2]", "data.augment.bev_rotation_deg=[-20, 20]"],
    )
    ds = make_dataset(on, "train")
    n = len(ds)
    a, b, again = ds[1], ds[n + 1], ds[1]  # epoch 0 and epoch 1 of sample 1
    assert torch.equal(a["images"], again["images"]) and torch.equal(a["bev_gt"], again["bev_gt"])
    assert not torch.equal(a["ego_T_cam"], b["ego_T_cam"]) and not torch.equal(a["intrinsics"], b["intrinsics"])
    assert torch.equal(make_dataset(on, "val")[0]["intrinsics"], make_dataset(cfg, "val")[0]["intrinsics"])
    sampler = EpochSampler(n, None, 0, tag_epoch=True)
    sampler.set_epoch(3)
    assert all(3 * n <= j < 4 * n for j in sampler)
    data = BiMapperData(with_overrides(on, ["train.num_workers=0", "train.batch_size=2"]))
    batch = next(iter(data.train_dataloader()))
    assert batch["images"].shape[0] == 2 and batch["bev_gt"].shape[0] == 2
    with pytest.raises(ConfigError, match="image_scale"):
        with_overrides(cfg, ["data.augment.image_scale=[1.2, 0.9]"])


def test_the_robust_augmented_preset_scales_images_with_k_and_leaves_the_ego_frame(tmp_path):
    from bimapper.config import with_overrides

    tiny = [
        "data.synthetic.scenes={train: 1, val: 1, test: 1}",
        "data.synthetic.frames=2",
        "data.synthetic.towns={train: 1, val: 1, test: 1}",
        f"gt.cache={tmp_path}",
    ]
    aug = load_config("synthetic-demo-robust-aug", tiny)
    plain = with_overrides(aug, ["data.augment.enabled=false"])
    a, b = make_dataset(aug, "train")[0], make_dataset(plain, "train")[0]
    scale = a["intrinsics"][:, 0, 0] / b["intrinsics"][:, 0, 0]  # one factor for every camera of the sample
    assert 0.85 <= float(scale[0]) <= 1.15 and torch.allclose(scale, scale[0]) and float(scale[0]) != 1.0
    assert torch.equal(a["ego_T_cam"], b["ego_T_cam"]) and torch.equal(a["bev_gt"], b["bev_gt"])  # no BEV rotation
