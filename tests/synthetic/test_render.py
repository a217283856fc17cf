"""Rendering geometry against projection by hand, occlusion, determinism."""

import math

import numpy as np
import pytest
import shapely
import torch
from shapely.geometry import Polygon

from bimapper.geometry import apply_transform, invert_transform, project
from bimapper.rigs import Rig, load_rig
from bimapper.synthetic.render import Lighting, RenderConfig, Renderer
from bimapper.synthetic.scene import SceneConfig, jitter_rig
from bimapper.synthetic.town import Box3D, flat_town


def _square_in_front(cam, distance: float, side: float) -> Polygon:
    """A ground square centred ``distance`` m along the camera's optical axis (projected on the ground)."""
    axis = cam.ego_T_cam[:3, 2]
    d = np.array([axis[0], axis[1]]) / np.linalg.norm(axis[:2])
    c = cam.ego_T_cam[:2, 3] + distance * d
    n = np.array([-d[1], d[0]])
    h = side / 2
    return Polygon([c + h * d + h * n, c - h * d + h * n, c - h * d - h * n, c + h * d - h * n])


def _paint_mask(img: np.ndarray) -> np.ndarray:
    """White paint on dark asphalt, not the blue sky."""
    img = img.astype(float)
    return (img.min(axis=2) > 150) & (np.abs(img[..., 0] - img[..., 2]) < 15)


def _pose(yaw=0.3, pitch=0.01, roll=-0.008, x=2.0, y=-1.0):
    from bimapper.geometry import make_transform, rotation_from_euler

    rot = rotation_from_euler(*(torch.tensor(v, dtype=torch.float64) for v in (yaw, pitch, roll)))
    return make_transform(rot, torch.tensor([x, y, 0.0], dtype=torch.float64)).numpy()


@pytest.mark.parametrize("rig_name", ["nuscenes-n015", "cam2bev-1_FRLR"])
@pytest.mark.parametrize("size", [(128, 352), (900, 1600)])
def test_marking_pixels_are_where_projection_puts_them(rig_name, size):
    rig = jitter_rig(
        load_rig(rig_name),
        np.random.default_rng(7),
        SceneConfig(
            jitter_pitch_deg=1.0, jitter_yaw_deg=1.0, jitter_roll_deg=1.0, jitter_height_m=0.05, jitter_focal=0.02
        ),
    ).resized(size)
    pose = _pose()
    # one fine texture level: this checks geometry, not texture filtering
    renderer_cfg = RenderConfig(supersample=1, noise_std=0.0, levels=((0.006, 15.0),))
    for cam in rig.cameras:
        square = _square_in_front(cam, 8.0, 3.0)  # placed via the ego frame, painted on the world ground z = 0
        flat = torch.tensor([[x, y, 0.0] for x, y in list(square.exterior.coords)[:4]], dtype=torch.float64)
        world = apply_transform(torch.from_numpy(pose), flat)
        world[:, 2] = 0.0
        town = flat_town("one-square", white=[Polygon(world[:, :2].numpy())])
        corners = apply_transform(invert_transform(torch.from_numpy(pose)), world)  # ego frame (body pitch / roll)
        one = Rig(rig.name, rig.image_size_hw, (cam,))
        paint = _paint_mask(Renderer(town, renderer_cfg).render(pose, one, lighting=Lighting())["images"][0])
        rows, cols = np.nonzero(paint)
        pix, valid = project(
            apply_transform(invert_transform(torch.from_numpy(cam.ego_T_cam)), corners),
            torch.from_numpy(cam.intrinsics),
        )
        assert valid.all() and len(rows) > 0, cam.name
        quad = Polygon(pix.numpy())  # the projected square, pixel coordinates (integer = pixel centre)
        painted = shapely.points(np.stack([cols, rows], -1).astype(float))
        # every painted pixel centre lies within 1 px of the projected square ...
        assert shapely.distance(quad, painted).max() <= 1.0, cam.name
        # ... and every pixel centre more than 1 px inside it is painted
        hh, ww = np.mgrid[0 : rig.image_size_hw[0], 0 : rig.image_size_hw[1]]
        inner = shapely.contains_xy(quad.buffer(-1.0), ww.ravel(), hh.ravel()).reshape(hh.shape)
        assert inner.sum() > 4 and paint[inner].all(), cam.name


def test_a_box_hides_the_marking_behind_it(nuscenes_rig):
    rig = nuscenes_rig.resized((128, 352))
    front = rig.cameras[1]
    square = _square_in_front(front, 12.0, 1.5)
    pose = np.eye(4)
    cfg = RenderConfig(noise_std=0.0)
    visible = Renderer(flat_town("s", white=[square]), cfg).render(pose, rig)["images"][1]
    wall = Box3D("vehicle", 6.5, 0.0, 0.0, 1.0, 4.0, 3.0, colour=(20, 40, 200))
    hidden = Renderer(flat_town("s", white=[square], boxes=[wall]), cfg).render(pose, rig, depth=True, semantic=True)
    corners = torch.tensor([[x, y, 0.0] for x, y in list(square.exterior.coords)[:4]], dtype=torch.float64)
    pix, _ = project(
        apply_transform(invert_transform(torch.from_numpy(front.ego_T_cam)), corners),
        torch.from_numpy(front.intrinsics),
    )
    hh, ww = np.mgrid[0:128, 0:352]
    region = shapely.contains_xy(Polygon(pix.numpy()).buffer(1.0), ww.ravel(), hh.ravel()).reshape(hh.shape)
    assert _paint_mask(visible)[region].sum() > 20
    assert _paint_mask(hidden["images"][1])[region].sum() == 0
    # the box's depth is its front face: 6.5 - 0.5 m ahead of the ego origin, minus the camera's x offset
    centre = hidden["depth"][1][64, 176]
    assert math.isclose(centre, 6.0 - front.ego_T_cam[0, 3], abs_tol=0.05)
    # the semantic image (Cam2BEV palette): the box is a car, the top rows sky, the bottom rows road
    sem = hidden["semantic"][1]
    assert tuple(sem[64, 176]) == (0, 0, 142) and tuple(sem[0, 5]) == (70, 130, 180)
    assert tuple(sem[127, 340]) == (128, 64, 128)


def test_rendering_is_deterministic():
    rig = load_rig("nuscenes-n015").resized((64, 176))
    town = flat_town("s", white=[Polygon([(5, -1), (7, -1), (7, 1), (5, 1)])])
    a = Renderer(town).render(_pose(), rig, noise_seed=5)["images"]
    b = Renderer(town).render(_pose(), rig, noise_seed=5)["images"]
    c = Renderer(town).render(_pose(), rig, noise_seed=6)["images"]
    assert np.array_equal(a, b) and not np.array_equal(a, c)
