import math

import torch
from hypothesis import given
from hypothesis import strategies as st

from bimapper.geometry import (
    apply_transform,
    crop_intrinsics,
    invert_transform,
    make_transform,
    project,
    resize_intrinsics,
    rotation_from_euler,
    scale_intrinsics,
    unproject,
)

# Camera axes (x right, y down, z forward) expressed in the ego frame for a level, forward camera.
FORWARD_R = torch.tensor([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]], dtype=torch.float64)
K = torch.tensor([[1000.0, 0, 800], [0, 1000, 450], [0, 0, 1]], dtype=torch.float64)


def _camera(yaw: float, height: float) -> torch.Tensor:
    rot = rotation_from_euler(torch.tensor(yaw, dtype=torch.float64), torch.tensor(0.0), torch.tensor(0.0)) @ FORWARD_R
    return make_transform(rot, torch.tensor([0.0, 0.0, height], dtype=torch.float64))


def test_ego_point_projects_to_hand_computed_pixel():
    # Camera at 1.5 m looking along ego +x; ego point (10, 0, 0) is 10 m ahead and 1.5 m below:
    # camera point (0, 1.5, 10) -> u = 800 + 1000 * 0 / 10 = 800, v = 450 + 1000 * 1.5 / 10 = 600.
    cam_T_ego = invert_transform(_camera(0.0, 1.5))
    p_cam = apply_transform(cam_T_ego, torch.tensor([[10.0, 0.0, 0.0]], dtype=torch.float64))
    assert torch.allclose(p_cam, torch.tensor([[0.0, 1.5, 10.0]], dtype=torch.float64), atol=1e-12)
    pix, valid = project(p_cam, K)
    assert torch.allclose(pix, torch.tensor([[800.0, 600.0]], dtype=torch.float64))
    assert valid.item()


def test_left_looking_camera_maps_ego_y_to_camera_z():
    cam_T_ego = invert_transform(_camera(math.pi / 2, 0.0))
    p_cam = apply_transform(cam_T_ego, torch.tensor([[0.0, 5.0, 0.0], [2.0, 0.0, 0.0]], dtype=torch.float64))
    # ego +y (left) is straight ahead; facing left, the car's forward (+x) is on the camera's right (+x_c).
    assert torch.allclose(p_cam, torch.tensor([[0.0, 0.0, 5.0], [2.0, 0.0, 0.0]], dtype=torch.float64), atol=1e-12)


def test_points_behind_the_camera_are_invalid():
    pix, valid = project(torch.tensor([[0.0, 0, 5], [0, 0, -5], [1, 1, 0]]), K.float())
    assert valid.tolist() == [True, False, False]
    assert torch.isfinite(pix).all()


def test_nuscenes_resize_follows_pixel_centre_rule(nuscenes_rig):
    k = nuscenes_rig.intrinsics(torch.float64)[1]  # CAM_FRONT at 1600 x 900
    small = resize_intrinsics(k, (900, 1600), (128, 352))
    assert math.isclose(small[0, 0].item(), 0.22 * 1266.417203046554, rel_tol=1e-12)
    assert math.isclose(small[0, 2].item(), 0.22 * (816.2670197447984 + 0.5) - 0.5, rel_tol=1e-12)
    assert math.isclose(small[1, 2].item(), (128 / 900) * (491.50706579294757 + 0.5) - 0.5, rel_tol=1e-12)
    assert math.isclose(small[1, 1].item(), (128 / 900) * 1266.417203046554, rel_tol=1e-12)


def test_crop_shifts_principal_point():
    k = crop_intrinsics(K, 100, 40)
    assert k[0, 2].item() == 700 and k[1, 2].item() == 410 and k[0, 0].item() == 1000


finite = st.floats(-20, 20, allow_nan=False)


@given(finite, finite, st.floats(0.5, 80), st.floats(0.1, 4), st.floats(0.1, 4))
def test_resized_k_projects_to_resampled_pixel(x, y, z, sx, sy):
    # A point's pixel in the resized image is the source pixel mapped with the same centre rule.
    p = torch.tensor([[x, y, z]], dtype=torch.float64)
    u, v = project(p, K)[0][0]
    u2, v2 = project(p, scale_intrinsics(K, sx, sy))[0][0]
    assert math.isclose(u2.item(), sx * (u.item() + 0.5) - 0.5, abs_tol=1e-8)
    assert math.isclose(v2.item(), sy * (v.item() + 0.5) - 0.5, abs_tol=1e-8)
    back = scale_intrinsics(scale_intrinsics(K, sx, sy), 1 / sx, 1 / sy)
    assert torch.allclose(back, K, atol=1e-9)


@given(finite, finite, st.floats(0.5, 80), st.integers(0, 500), st.integers(0, 300))
def test_crop_k_projects_to_shifted_pixel(x, y, z, left, top):
    p = torch.tensor([[x, y, z]], dtype=torch.float64)
    pix = project(p, K)[0]
    assert torch.allclose(
        project(p, crop_intrinsics(K, left, top))[0], pix - torch.tensor([left, top], dtype=torch.float64)
    )


@given(finite, finite, st.floats(0.5, 80))
def test_unproject_inverts_project(x, y, z):
    p = torch.tensor([[x, y, z]], dtype=torch.float64)
    pix, _ = project(p, K)
    assert torch.allclose(unproject(pix, p[:, 2], K), p, atol=1e-9)
