import math

import pytest
import torch
import torch.nn.functional as F

from bimapper.errors import ConfigError
from bimapper.geometry import BEVGrid, CameraPlaneGrid


def test_default_grid_shape_and_first_cell():
    grid = BEVGrid.nuscenes()
    assert grid.shape == (200, 400)
    centres = grid.cell_centres(torch.float64)
    assert centres.shape == (200, 400, 2)
    assert torch.allclose(centres[0, 0], torch.tensor([-29.925, -14.925], dtype=torch.float64))
    assert torch.allclose(centres[-1, -1], torch.tensor([29.925, 14.925], dtype=torch.float64))
    # row 0 is ego right (ymin), column 0 is behind (xmin)
    assert centres[0, 0, 1] < centres[1, 0, 1] and centres[0, 0, 0] < centres[0, 1, 0]


def test_presets():
    assert BEVGrid.cam2bev().shape == (256, 512)
    assert BEVGrid.cam2bev_reference().shape == (200, 400)
    assert BEVGrid.nuscenes().scaled(2).shape == (100, 200)
    assert BEVGrid.nuscenes().scaled(4).shape == (50, 100)
    assert math.isclose(BEVGrid.nuscenes().scaled(2).res[0], 0.3)


def test_extent_not_whole_cells_is_config_error():
    with pytest.raises(ConfigError, match="xbound.*not a whole number"):
        BEVGrid((-30.0, 30.0, 0.7), (-15.0, 15.0, 0.15))
    with pytest.raises(ConfigError, match="ybound"):
        BEVGrid((-30.0, 30.0, 0.15), (15.0, -15.0, 0.15))
    with pytest.raises(ConfigError, match="divisible by 8"):
        BEVGrid((-30.0, 30.0, 0.6), (-15.0, 15.0, 0.15)).check_divisible(8)


def test_metres_to_index_is_floor():
    grid = BEVGrid.nuscenes()
    xy = torch.tensor([[-30.0, -15.0], [-29.86, -14.99], [-29.84, 14.99], [29.99, 0.0], [30.0, 0.0], [-30.01, 0.0]])
    index, inside = grid.metres_to_index(xy)
    assert index.tolist() == [[0, 0], [0, 0], [1, 199], [399, 100], [400, 100], [-1, 100]]
    assert inside.tolist() == [True, True, True, True, False, False]
    # cell edges land in the upper cell, also for float32 input
    edges = torch.tensor([[0.0, 0.0], [15.0, 7.5]], dtype=torch.float32)
    assert grid.metres_to_index(edges)[0].tolist() == [[200, 100], [300, 150]]


def test_index_and_pixel_transforms_agree():
    grid = BEVGrid.nuscenes()
    assert torch.allclose(grid.index_to_metres(torch.tensor([0, 0])), torch.tensor([-29.925, -14.925]))
    pix = grid.pix_T_ego() @ torch.tensor([-29.925, -14.925, 1.0], dtype=torch.float64)
    assert torch.allclose(pix, torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64), atol=1e-9)
    assert torch.allclose(grid.pix_T_ego() @ grid.ego_T_pix(), torch.eye(3, dtype=torch.float64), atol=1e-12)
    pix = grid.pix_T_ego() @ torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)  # ego origin: the corner of 4 cells
    assert torch.allclose(pix[:2], torch.tensor([199.5, 99.5], dtype=torch.float64))


def test_grid_sample_at_cell_centres_reproduces_the_map():
    grid = BEVGrid((-3.0, 3.0, 0.5), (-2.0, 2.0, 0.5))
    bev = torch.arange(grid.ny * grid.nx, dtype=torch.float32).reshape(1, 1, grid.ny, grid.nx)
    coords = grid.metres_to_grid_sample(grid.cell_centres()).unsqueeze(0)
    out = F.grid_sample(bev, coords, align_corners=False)
    assert torch.allclose(out, bev)


def test_camera_plane_grid_cells():
    plane = CameraPlaneGrid()  # paper default: 128 x 352 over x_c [-5, 5], z_c [3, 29]
    assert plane.res == (10 / 128, 26 / 352)
    centres = plane.cell_centres(torch.float64)
    assert centres.shape == (128, 352, 2)
    assert torch.allclose(centres[0, 0], torch.tensor([-5 + 5 / 128, 3 + 13 / 352], dtype=torch.float64))
    coarse = plane.with_shape((32, 88))
    assert coarse.res == (10 / 32, 26 / 88) and coarse.zbound == plane.zbound
    assert torch.allclose(coarse.cell_points()[0, 0], torch.tensor([-5 + 5 / 32, 1.0, 3 + 13 / 88]))
    with pytest.raises(ConfigError, match="in front"):
        CameraPlaneGrid(zbound=(-1.0, 5.0))


def test_camera_plane_grid_sample_reproduces_plane_maps():
    plane = CameraPlaneGrid(shape=(8, 22))
    values = torch.randn(1, 3, 8, 22)
    coords = plane.metres_to_grid_sample(plane.cell_centres()).unsqueeze(0)  # (1, Xc, Zc, 2)
    assert torch.allclose(F.grid_sample(values, coords, align_corners=False), values, atol=1e-5)
