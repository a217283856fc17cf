"""Geometry inside the model, against independent computations."""

import numpy as np
import pytest
import torch

from bimapper.bench.random_batch import random_batch
from bimapper.config import load_config
from bimapper.geometry import BEVGrid, CameraPlaneGrid, camplane_to_ego
from bimapper.models import build_model
from bimapper.models.lv import ipm_images, merge_to_ego


def _checker(h: int, w: int, square: int = 7) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w]
    base = ((yy // square + xx // square) % 2).astype(np.float64)
    rgb = np.stack([base * 200 + 20, (xx % 256) * 1.0, (yy % 256) * 1.0])  # (3, H, W) in 0..255
    return rgb.astype(np.uint8)


def _bilinear_zero_outside(img: np.ndarray, u: float, v: float) -> np.ndarray:
    """Independent bilinear sample with integer pixel centres and zeros outside the image."""
    c, h, w = img.shape
    if not (-0.5 <= u <= w - 0.5 and -0.5 <= v <= h - 0.5):
        return np.zeros(c)
    u0, v0 = int(np.floor(u)), int(np.floor(v))
    out = np.zeros(c)
    for dv in (0, 1):
        for du in (0, 1):
            x, y = u0 + du, v0 + dv
            wgt = (1 - abs(u - x)) * (1 - abs(v - y))
            if 0 <= x < w and 0 <= y < h:
                out += wgt * img[:, y, x]
    return out


def _independent_ipm(img: np.ndarray, k: np.ndarray, plane: CameraPlaneGrid) -> np.ndarray:
    out = np.zeros((3, *plane.shape))
    rx, rz = plane.res
    for i in range(plane.shape[0]):
        for j in range(plane.shape[1]):
            x = plane.xbound[0] + (i + 0.5) * rx
            z = plane.zbound[0] + (j + 0.5) * rz
            u = k[0, 0] * x / z + k[0, 1] * plane.height / z + k[0, 2]
            v = k[1, 1] * plane.height / z + k[1, 2]
            out[:, i, j] = _bilinear_zero_outside(img, u, v)
    return out / 255.0


def _batch_from(img: np.ndarray, k: np.ndarray) -> dict:
    return {"images": torch.from_numpy(img)[None, None], "intrinsics": torch.tensor(k, dtype=torch.float32)[None, None]}


def test_lv_ipm_matches_independent_projection():
    img = _checker(96, 160)
    k = np.array([[90.0, 0, 81.3], [0, 95.0, 40.7], [0, 0, 1]])
    plane = CameraPlaneGrid(height=1.0, xbound=(-5.0, 5.0), zbound=(3.0, 29.0), shape=(24, 40))
    got = ipm_images(_batch_from(img, k), plane)[0, 0].numpy()
    want = _independent_ipm(img, k, plane)
    assert (want == 0).all(axis=0).any() and (want > 0).any()  # some cells fall outside the image
    assert np.abs(got - want).max() < 1e-4


def test_lv_ipm_fine_sampling_is_area_averaged():
    img = _checker(96, 160)
    k = np.array([[90.0, 0, 81.3], [0, 95.0, 40.7], [0, 0, 1]])
    plane = CameraPlaneGrid(shape=(12, 20))
    got = ipm_images(_batch_from(img, k), plane, sample_shape=(24, 40))[0, 0].numpy()
    fine = _independent_ipm(img, k, plane.with_shape((24, 40)))
    want = fine.reshape(3, 12, 2, 20, 2).mean(axis=(2, 4))
    assert np.abs(got - want).max() < 1e-4


def test_images_ipm_is_preferred_over_images():
    img = _checker(96, 160)
    k = np.array([[90.0, 0, 81.3], [0, 95.0, 40.7], [0, 0, 1]])
    batch = _batch_from(np.zeros_like(img), k)
    batch["images_ipm"], batch["intrinsics_ipm"] = _batch_from(img, k).values()
    plane = CameraPlaneGrid(shape=(12, 20))
    assert ipm_images(batch, plane).abs().sum() > 0


@pytest.fixture(scope="module")
def paper_lv():
    """The LV stream of a model at the paper geometry (nuScenes rig, 100 x 200 merge grid, 32 x 88 planes)."""
    return build_model(load_config(None, ["model.name=lv_only", "model.aml.mode=off"])).lv


@pytest.mark.parametrize(
    ("camera", "cell"), [("CAM_FRONT", (20, 40)), ("CAM_FRONT_LEFT", (10, 25)), ("CAM_BACK_RIGHT", (16, 30))]
)
def test_plane_impulse_lands_where_the_extrinsics_predict(paper_lv, nuscenes_rig, camera, cell):
    lv = paper_lv
    ego_T_cam = nuscenes_rig.ego_T_cam()[None]  # (1, 6, 4, 4)
    n = nuscenes_rig.camera_names.index(camera)
    maps = torch.zeros(1, 6, 1, *lv.feat_plane.shape)
    maps[0, n, 0, cell[0], cell[1]] = 1.0
    grid, valid = lv.sampling_grid(ego_T_cam)
    bev = merge_to_ego(maps, grid, valid)[0, 0]  # (100, 200)
    centre = lv.feat_plane.cell_centres(torch.float64)[cell]
    xy = camplane_to_ego(centre[None], lv.feat_plane.height, ego_T_cam[0, n].double())[0]
    mid: BEVGrid = lv.mid_grid
    index, inside = mid.metres_to_index(xy)
    assert inside
    assert bev[index[1], index[0]] > 0.2  # the predicted cell responds ...
    peak = torch.nonzero(bev == bev.max())[0]
    assert (peak - index.flip(0)).abs().max() <= 1  # ... and the peak is there or next to it
    centres = mid.cell_centres(torch.float64)
    mass = (centres * bev[..., None].double()).sum((0, 1)) / bev.sum()
    assert torch.allclose(mass, xy, atol=0.1)  # response centred on the impulse's ego point (metres)
    # nothing appears where no other camera was lit
    assert bev.sum() > 0 and (bev > 0).sum() < 30


def test_merge_modes():
    maps = torch.tensor([-1.0, 5.0]).view(1, 2, 1, 1, 1).expand(1, 2, 1, 4, 4).contiguous()
    grid = torch.zeros(1, 2, 1, 3, 2)  # every ego cell samples the plane centre
    valid = torch.tensor([[[[True, True, False]], [[False, True, False]]]])  # (1, 2, 1, 3)
    merged = merge_to_ego(maps, grid, valid)
    assert merged.flatten().tolist() == [-1.0, 5.0, 0.0]  # valid max; 0 where none sees
    assert merge_to_ego(maps, grid, valid, "reference").flatten().tolist() == [0.0, 5.0, 0.0]  # max with zeros


def test_forward_moves_lv_features_with_the_batch_extrinsics():
    """Through ``forward``: turning the whole rig 180 degrees about ego z (same images) turns the LV ego
    features 180 degrees on the symmetric grid; shifting it 1 mid-grid cell along x shifts them 1 column."""
    cfg = load_config("tiny-cpu", ["model.name=lv_only", "model.aml.mode=off"])
    model = build_model(cfg).eval()
    batch = random_batch(cfg, 1, targets=False)
    turn = torch.eye(4, dtype=batch["ego_T_cam"].dtype)
    turn[0, 0] = turn[1, 1] = -1.0
    shift = torch.eye(4, dtype=batch["ego_T_cam"].dtype)
    shift[0, 3] = cfg.grid.build().scaled(2).res[0]  # one cell of the (Y/2, X/2) merge grid
    with torch.no_grad():
        base = model(batch)
        turned = model({**batch, "ego_T_cam": turn @ batch["ego_T_cam"]})
        shifted = model({**batch, "ego_T_cam": shift @ batch["ego_T_cam"]})
    lv, seen = base["lv_bev"], base["lv_seen"]
    assert not torch.allclose(lv, lv.flip(-1, -2), atol=1e-3)  # not symmetric by itself
    assert torch.equal(turned["lv_seen"], seen.flip(-1, -2))
    assert torch.allclose(turned["lv_bev"], lv.flip(-1, -2), atol=1e-5)
    # ego x grows with the column: content seen at column j now appears at column j + 1
    inner = seen[..., :-1] & shifted["lv_seen"][..., 1:]
    assert inner.sum() > 1000
    assert torch.allclose(shifted["lv_bev"][..., 1:][:, :, inner[0]], lv[..., :-1][:, :, inner[0]], atol=1e-4)
