"""The baselines' view transforms against hand-computed geometry, and every baseline as a model.

Hand camera: level, at ego (0, 0, 1.5), looking along ego x (camera x = ego -y, camera y = ego -z);
a 8 x 22 feature map with f = 16, c = (10.5, 3.5). The tiny preset's intermediate grid has cells of
0.75 m with centres at x = -29.625 + 0.75 k, y = -14.625 + 0.75 j.
"""

import math

import pytest
import torch

from bimapper.bench.random_batch import random_batch
from bimapper.config import load_config
from bimapper.geometry import BEVGrid, make_transform
from bimapper.geometry.views import frustum_points
from bimapper.losses import BiMapperLoss
from bimapper.models import MODELS, build_model
from bimapper.models.baselines import splat
from bimapper.models.bevformer import SpatialCrossAttention

GRID = BEVGrid((-30.0, 30.0, 0.375), (-15.0, 15.0, 0.375))  # the tiny preset's; intermediate 0.75 m
MID = GRID.scaled(2)
K = torch.tensor([[16.0, 0.0, 10.5], [0.0, 16.0, 3.5], [0.0, 0.0, 1.0]])
FEAT_HW = (8, 22)
BASELINES = ["ipm_cb", "vpn", "hdmapnet", "lss", "bevformer"]


def _camera(yaw_deg: float = 0.0) -> torch.Tensor:
    """ego_T_cam of the hand camera turned by ``yaw_deg`` about ego z."""
    forward = torch.tensor([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # columns: camera x, y, z in ego
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    yaw = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return make_transform(yaw @ forward, torch.tensor([0.0, 0.0, 1.5]))


def _ramp(shape: tuple[int, int]) -> torch.Tensor:
    """``(1, 1, 2, H, W)``: channel 0 = column index, channel 1 = row index (bilinear sampling returns
    the sampled position exactly)."""
    rows, cols = torch.meshgrid(torch.arange(shape[0]).float(), torch.arange(shape[1]).float(), indexing="ij")
    return torch.stack([cols, rows]).view(1, 1, 2, *shape)


def _tiny(name: str, *sets: str):
    aml = [] if name == "bimapper" else ["model.aml.mode=off"]
    return load_config("tiny-cpu", [f"model.name={name}", *aml, *sets])


def test_ipm_sends_a_ground_cell_to_the_pixel_computed_by_hand():
    # ego ground point (10.125, 0.375, 0) (a cell centre): camera (x, y, z) = (-0.375, 1.5, 10.125),
    # so u = 16 * -0.375 / 10.125 + 10.5 = 9.9074, v = 16 * 1.5 / 10.125 + 3.5 = 5.8704
    ipm = build_model(_tiny("ipm_cb")).gv
    out = ipm.warp(_ramp(FEAT_HW), K.view(1, 1, 3, 3), _camera().view(1, 1, 4, 4))  # (1, 2, 40, 80)
    k, j = 53, 20
    assert MID.index_to_metres(torch.tensor([k, j])).tolist() == [10.125, 0.375]
    u, v = out[0, :, j, k].tolist()
    assert u == pytest.approx(16 * -0.375 / 10.125 + 10.5, abs=1e-4) and v == pytest.approx(
        16 * 1.5 / 10.125 + 3.5, abs=1e-4
    )
    assert (out[0, :, :, :40] == 0).all()  # behind the camera (x < 0): nothing


def test_lss_frustum_point_lands_in_the_hand_computed_cell_and_splats_there():
    # pixel (12, 5) at depth 10: camera (0.9375, 0.9375, 10) -> ego (10, -0.9375, 0.5625) ->
    # intermediate cell col floor(40 / 0.75) = 53, row floor(14.0625 / 0.75) = 18
    depths = torch.arange(4.0, 45.0, 1.0)
    points = frustum_points(K.view(1, 1, 3, 3), _camera().view(1, 1, 4, 4), FEAT_HW, depths)  # (1, 1, D, 8, 22, 3)
    p = points[0, 0, 6, 5, 12]  # depth bin 6 = 10 m
    assert p.tolist() == pytest.approx([10.0, -0.9375, 0.5625], abs=1e-5)
    volume = torch.zeros(1, points[0].numel() // 3, 3)
    flat = ((6 * 8) + 5) * 22 + 12
    volume[0, flat] = torch.tensor([1.0, 2.0, 3.0])
    bev = splat(volume, points.reshape(1, -1, 3), MID, (-10.0, 10.0))
    assert bev[0, :, 18, 53].tolist() == [1.0, 2.0, 3.0] and bev.sum() == 6.0


def test_hdmapnet_top_down_map_turns_with_the_camera():
    hd = build_model(_tiny("hdmapnet")).gv
    xc, zc = hd.top_hw  # (x_c cells, z_c cells) = (40, 20)? the GV grid's cell count, transposed
    rx, rz = 30.0 / xc, 30.0 / zc
    ramp = _ramp((xc, zc))  # channel 0 = z_c column, channel 1 = x_c row
    metric = torch.stack([-15.0 + (ramp[0, 0, 1] + 0.5) * rx, (ramp[0, 0, 0] + 0.5) * rz]).view(1, 1, 2, xc, zc)
    forward = hd.to_ego(metric, _camera(0.0).view(1, 1, 4, 4))
    left = hd.to_ego(metric, _camera(90.0).view(1, 1, 4, 4))
    # the ground point 10.125 m ahead, 0.375 m to the left is (x_c, z_c) = (-0.375, 10.125) for the
    # forward camera; turned 90 degrees left, the same camera point lies at ego (-0.375, 10.125)
    assert forward[0, :, 20, 53].tolist() == pytest.approx([-0.375, 10.125], abs=1e-4)
    assert left[0, :, 33, 39].tolist() == pytest.approx([-0.375, 10.125], abs=1e-4)
    assert (forward[0, :, :, :40] == 0).all() and (left[0, :, :20, :] == 0).all()  # behind each camera: nothing


def test_bevformer_reference_point_projects_to_the_hand_pixel():
    bev = build_model(_tiny("bevformer")).gv
    grid, valid = bev.project(K.view(1, 1, 3, 3), _camera().view(1, 1, 4, 4), FEAT_HW)
    ref = bev.reference_points()
    q = int(((ref[:, 0, 0] - 9.75).abs() + (ref[:, 0, 1] - 0.75).abs()).argmin())  # query (9.75, 0.75)
    assert ref[q, :, :2].tolist() == [[9.75, 0.75]] * 4 and ref[q, :, 2].tolist() == [-1.0, 0.0, 1.0, 2.0]
    z = 1  # height 0: camera (-0.75, 1.5, 9.75) -> u = 16 * -0.75 / 9.75 + 10.5, v = 16 * 1.5 / 9.75 + 3.5
    u, v = 16 * -0.75 / 9.75 + 10.5, 16 * 1.5 / 9.75 + 3.5
    expected = [(u + 0.5) * 2 / 22 - 1, (v + 0.5) * 2 / 8 - 1]
    assert grid[0, 0, q, z].tolist() == pytest.approx(expected, abs=1e-5) and valid[0, 0, q, z]
    behind = ref[:, 0, 0] < 0
    assert not valid[0, 0, behind].any()


def test_bevformer_query_outside_every_image_gets_no_image_contribution():
    torch.manual_seed(0)
    layer = SpatialCrossAttention(channels=8, heights=2, points=3, heads=2, ffn_ratio=2)
    query = torch.randn(1, 5, 8)
    feat = torch.randn(1, 2, 8, 4, 6)
    ref = torch.rand(1, 2, 5, 2, 2) * 2 - 1
    valid = torch.ones(1, 2, 5, 2, dtype=torch.bool)
    valid[:, :, 3] = False  # query 3 sees no camera
    out = layer.attend(query, feat, ref, valid)
    assert (out[0, 3] == 0).all() and (out[0, [0, 1, 2, 4]].abs().sum(-1) > 0).all()
    other = layer.attend(query, torch.randn_like(feat), ref, valid)
    assert torch.equal(out[0, 3], other[0, 3]) and not torch.equal(out[0, 0], other[0, 0])


@pytest.mark.parametrize("name", BASELINES)
def test_every_baseline_parameter_gets_a_gradient(name):
    cfg = _tiny(name)
    model = build_model(cfg)
    batch = random_batch(cfg, 2)
    BiMapperLoss(cfg)(model(batch), batch, 0)["loss"].backward()
    # every parameter is in the graph (zero-initialised residual BNs make some gradients 0 at init)
    assert [n for n, p in model.named_parameters() if p.grad is None] == []
    assert model.gv.encoder.fuse16.convs[0][0].weight.grad.abs().sum() > 0  # the view transform passes gradient


@pytest.mark.parametrize("kind", ["lss", "hdmapnet"])
def test_table9_lv_stream_fused_into_a_baseline(kind):
    cfg = _tiny("bimapper", f"model.gv.kind={kind}")
    model = build_model(cfg)
    out = model(random_batch(cfg, 1))
    assert {"gv_bev", "lv_bev", "camplane_logits", "aml_gv_logits", "aml_lv_logits"} <= set(out)
    assert type(model.gv).__name__ == {"lss": "LSSStream", "hdmapnet": "HDMapNetStream"}[kind]


def test_baseline_names_fix_their_view_transform():
    assert set(BASELINES) <= set(MODELS.names())
    with pytest.raises(Exception, match=r"model.gv.kind: model 'lss' is the 'lss' view transform, got 'ipm'"):
        build_model(_tiny("lss", "model.gv.kind=ipm"))


@pytest.mark.parametrize("name", BASELINES)
@pytest.mark.parametrize("config", ["cam2bev-tiny", "nuscenes-mini"])
def test_every_baseline_fits_the_other_datasets_configs(name, config):
    # Cam2BEV: 4 cameras, 3 classes without background, its own grid; nuScenes: the tiny model on v1.0-mini
    cfg = load_config(config, [f"model.name={name}", "model.aml.mode=off"])
    model = build_model(cfg)
    batch = random_batch(cfg, 1)
    out = model(batch)
    assert out["bev_logits"].shape == (1, cfg_classes(cfg), *cfg.grid.build().shape)
    BiMapperLoss(cfg)(out, batch, 0)["loss"].backward()


@pytest.mark.parametrize("name", BASELINES)
def test_every_baseline_runs_under_bf16_autocast(name):
    # what training and `eval --device cuda` run on a GPU, here with the CPU's bf16 autocast
    cfg = _tiny(name)
    model = build_model(cfg).eval()
    batch = random_batch(cfg, 1)
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        logits = model(batch)["bev_logits"]
    assert torch.isfinite(logits.float()).all()


def cfg_classes(cfg) -> int:
    from bimapper.data.classes import get_class_set

    return get_class_set(cfg.data.classes).num_classes
