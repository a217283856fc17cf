"""The yaw-only ego frame and the grids' numpy face, against hand-computed numbers."""

import math

import numpy as np
import torch
from shapely.affinity import affine_transform
from shapely.geometry import Point

from bimapper.geometry import BEVGrid, CameraPlaneGrid, FlatPose, make_transform, rotation_from_euler


def _pose(yaw_deg: float, x: float, y: float, pitch_deg: float = 0.0) -> np.ndarray:
    angles = torch.tensor([math.radians(yaw_deg), math.radians(pitch_deg), 0.0], dtype=torch.float64)
    r = rotation_from_euler(angles[0], angles[1], angles[2])
    return make_transform(r, torch.tensor([x, y, 1.5], dtype=torch.float64)).numpy()


def test_flat_pose_by_hand():
    flat = FlatPose.of(_pose(90.0, 10.0, 5.0, pitch_deg=3.0))  # pitch and z are dropped
    assert math.isclose(flat.yaw, math.pi / 2) and (flat.tx, flat.ty) == (10.0, 5.0)
    gx, gy = flat.to_global(np.array([1.0]), np.array([0.0]))  # one metre ahead
    assert np.allclose([gx[0], gy[0]], [10.0, 6.0])
    assert np.allclose(flat.to_ego(np.array([[10.0, 6.0], [9.0, 5.0]])), [[1.0, 0.0], [0.0, 1.0]])


def test_affine_coefficients_are_the_same_mappings():
    flat = FlatPose.of(_pose(-37.0, 123.4, -56.7))
    p = np.array([[3.0, -2.0]])
    g = affine_transform(Point(*p[0]), flat.to_global_affine())
    assert np.allclose([g.x, g.y], np.stack(flat.to_global(p[:, 0], p[:, 1]), -1)[0])
    back = affine_transform(g, flat.to_ego_affine())
    assert np.allclose([back.x, back.y], p[0], atol=1e-9)


def test_numpy_and_torch_index_share_one_rounding_rule():
    grid = BEVGrid.nuscenes()
    # y = 0 sits on the edge between rows 99 and 100: 15 / 0.15 = 99.99999999999999 in float64
    noisy = np.array([[0.0, 1e-14], [0.0, -1e-14], [-29.999999999999996, 0.0], [29.99, 14.99]])
    index, inside = grid.metres_to_index_np(noisy)
    assert index.tolist() == [[200, 100], [200, 100], [0, 100], [399, 199]] and inside.all()
    t_index, t_inside = grid.metres_to_index(torch.from_numpy(noisy))
    assert t_index.tolist() == index.tolist() and t_inside.tolist() == inside.tolist()
    assert grid.metres_to_index_np(np.array([[30.0, 0.0]]))[1].tolist() == [False]


def test_axis_centres_match_the_cell_centres():
    grid, plane = BEVGrid.nuscenes(), CameraPlaneGrid(shape=(32, 88))
    xs, ys = grid.axis_centres()
    centres = grid.cell_centres(torch.float64).numpy()
    assert np.array_equal(xs, centres[0, :, 0]) and np.array_equal(ys, centres[:, 0, 1])
    assert np.isclose(xs[0], -29.925) and np.isclose(ys[-1], 14.925) and len(xs) == 400
    xc, zc = plane.axis_centres()
    pc = plane.cell_centres(torch.float64).numpy()
    assert np.array_equal(xc, pc[:, 0, 0]) and np.array_equal(zc, pc[0, :, 1])
