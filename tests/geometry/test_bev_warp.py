"""Warping a BEV state into the current ego frame, against hand-computed shifts and rotations."""

import math

import pytest
import torch

from bimapper.geometry import BEVGrid, make_transform, rotation_from_euler
from bimapper.geometry.bev_warp import flat_relative_pose, warp_bev

GRID = BEVGrid((-30.0, 30.0, 0.375), (-15.0, 15.0, 0.375))  # 80 x 160
SQUARE = BEVGrid((-10.0, 10.0, 1.0), (-10.0, 10.0, 1.0))  # 20 x 20


def _pose(x=0.0, y=0.0, yaw=0.0, pitch=0.0, roll=0.0, z=0.0) -> torch.Tensor:
    rot = rotation_from_euler(*(torch.tensor(v, dtype=torch.float64) for v in (yaw, pitch, roll)))
    return make_transform(rot, torch.tensor([x, y, z], dtype=torch.float64))[None]


def _state(grid: BEVGrid, channels: int = 2) -> torch.Tensor:
    return torch.rand(1, channels, *grid.shape, generator=torch.Generator().manual_seed(0))


def test_the_identity_pose_changes_nothing():
    s = _state(GRID).double()  # float64: exact to rounding (float32 sampling coordinates move it ~1e-6)
    warped, valid = warp_bev(s, flat_relative_pose(_pose(3, 4, 0.7), _pose(3, 4, 0.7)), GRID)
    assert valid.all() and torch.allclose(warped, s, atol=1e-12)
    warped32, _ = warp_bev(s.float(), flat_relative_pose(_pose(3, 4, 0.7), _pose(3, 4, 0.7)), GRID)
    assert torch.allclose(warped32, s.float(), atol=1e-5)


def test_driving_k_cells_forward_shifts_the_state_k_cells_back_and_uncovers_the_front():
    s, k = _state(GRID), 5
    prev, cur = _pose(10.0, -2.0, 0.0), _pose(10.0 + k * 0.375, -2.0, 0.0)
    warped, valid = warp_bev(s, flat_relative_pose(prev, cur), GRID)
    # current column j (x) is previous column j + k; the last k columns were never seen
    assert torch.allclose(warped[..., :-k], s[..., k:], atol=1e-5)
    assert valid[..., :-k].all() and not valid[..., -k:].any() and (warped[..., -k:] == 0).all()
    # the same motion with the ego pointing along global y: the shift is still along ego x
    prev, cur = _pose(0, 0, math.pi / 2), _pose(0, k * 0.375, math.pi / 2)
    warped2, valid2 = warp_bev(s, flat_relative_pose(prev, cur), GRID)
    assert torch.allclose(warped2, warped, atol=1e-5) and torch.equal(valid2, valid)


def test_a_90_degree_left_turn_rotates_the_state():
    s = _state(SQUARE, 1)
    warped, valid = warp_bev(s, flat_relative_pose(_pose(0, 0, 0.0), _pose(0, 0, math.pi / 2)), SQUARE)
    # a current cell (x, y) was at (-y, x) before: rows are y, columns x
    ref = torch.empty_like(s)
    n = SQUARE.shape[0]
    for r in range(n):
        for c in range(n):
            ref[0, 0, r, c] = s[0, 0, c, n - 1 - r]
    assert valid.all() and torch.allclose(warped, ref, atol=1e-5)


def test_a_half_cell_shift_averages_neighbours_and_pitch_roll_height_are_ignored():
    s = _state(SQUARE, 1)
    warped, valid = warp_bev(s, flat_relative_pose(_pose(), _pose(x=0.5)), SQUARE)
    assert torch.allclose(warped[..., :-1], 0.5 * (s[..., :-1] + s[..., 1:]), atol=1e-6)
    assert not valid[..., -1].any() and valid[..., :-1].all()  # the last column's point is past the centres
    tilted = flat_relative_pose(_pose(pitch=0.05, roll=-0.03, z=1.2), _pose(x=0.5, pitch=-0.02, z=-0.4))
    assert torch.allclose(tilted, flat_relative_pose(_pose(), _pose(x=0.5)), atol=1e-12)
    with pytest.raises(AssertionError, match="not on the grid"):
        warp_bev(_state(GRID), flat_relative_pose(_pose(), _pose()), SQUARE)
