"""Model shapes and gradients for the paper config (one forward/backward), Cam2BEV and the tiny preset."""

import pytest
import torch

from bimapper.bench.random_batch import random_batch
from bimapper.config import load_config
from bimapper.losses import BiMapperLoss
from bimapper.models import build_model


@pytest.fixture(scope="module")
def paper_run():
    torch.manual_seed(0)
    cfg = load_config(None)  # the paper / nuScenes configuration
    model = build_model(cfg)
    batch = random_batch(cfg, 1)
    out = model(batch)
    losses = BiMapperLoss(cfg)(out, batch, 5)
    losses["loss"].backward()
    return cfg, model, out, losses


@pytest.mark.slow
def test_paper_config_output_shapes(paper_run):
    _, _, out, losses = paper_run
    assert out["bev_logits"].shape == (1, 4, 200, 400)
    assert out["camplane_logits"].shape == (1, 6, 4, 32, 88)
    assert out["gv_bev"].shape == out["lv_bev"].shape == (1, 64, 100, 200)
    assert out["aml_gv_logits"].shape == out["aml_lv_logits"].shape == (1, 2, 100, 200)
    assert set(losses) == {"bev", "asl", "aml_lv_to_gv", "aml_gv_to_lv", "loss"}
    assert all(torch.isfinite(v) for v in losses.values())


@pytest.mark.slow
def test_paper_config_parameter_counts(paper_run):
    _, model, _, _ = paper_run
    mlp = sum(p.numel() for n, p in model.gv.named_parameters() if n.startswith(("fc1", "fc2")))
    assert mlp == 6 * (176 * 5000 + 5000 + 5000 * 5000 + 5000) == 155_340_000
    total = sum(p.numel() for p in model.parameters())
    assert 165e6 < total < 175e6  # the paper model: about 171 M


@pytest.mark.slow
def test_paper_config_backward_reaches_every_parameter(paper_run):
    _, model, _, _ = paper_run
    missing = [n for n, p in model.named_parameters() if p.grad is None]
    assert missing == []
    assert all(torch.isfinite(p.grad).all() for p in model.parameters())


def test_cam2bev_four_cameras_and_its_grid():
    cfg = load_config(
        None,
        [
            "data.rig=cam2bev-1_FRLR",
            "data.classes=cam2bev",
            "data.image_size_hw=[128, 256]",
            "grid.xbound=[-35.30732, 35.30732, 0.137919219]",
            "grid.ybound=[-17.65366, 17.65366, 0.137919219]",
            "model.gv.hidden=256",
            "model.channels=16",
            "model.decoder.widths=[16, 32, 64]",
            "model.decoder.up_channels=[32, 16]",
            "camplane.ipm_shape=[64, 192]",
            "camplane.asl_shape=[16, 48]",
        ],
    )
    model = build_model(cfg)
    out = model(random_batch(cfg, 2, targets=False))
    assert out["bev_logits"].shape == (2, 3, 256, 512)
    assert out["camplane_logits"].shape == (2, 4, 3, 16, 48)
    assert out["gv_bev"].shape == (2, 16, 128, 256)


def test_tiny_preset_shapes_and_second_step_gradients():
    torch.manual_seed(0)
    cfg = load_config("tiny-cpu")
    model = build_model(cfg)
    batch = random_batch(cfg, 2)
    out = model(batch)
    assert out["bev_logits"].shape == (2, 4, 80, 160)
    assert out["gv_bev"].shape == (2, 32, 40, 80)
    assert out["camplane_logits"].shape == (2, 6, 4, 16, 48)
    assert model.gv.mlp_hw == (20, 40)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    BiMapperLoss(cfg)(out, batch, 5)["loss"].backward()
    opt.step()
    opt.zero_grad()
    BiMapperLoss(cfg)(model(batch), batch, 5)["loss"].backward()
    bad = [
        n
        for n, p in model.named_parameters()
        if p.grad is None or not torch.isfinite(p.grad).all() or p.grad.abs().max() == 0
    ]
    assert bad == []


def test_eval_forward_is_deterministic():
    cfg = load_config("tiny-cpu")
    model = build_model(cfg).eval()
    batch = random_batch(cfg, 1, targets=False)
    with torch.no_grad():
        a, b = model(batch), model(batch)
    assert all(torch.equal(a[k], b[k]) for k in a)
