"""The BEV memory: streaming equals the clip, a reset forgets, unseen cells take the new features."""

import pytest
import torch

from bimapper.geometry import BEVGrid, make_transform, rotation_from_euler
from bimapper.geometry.bev_warp import flat_relative_pose
from bimapper.models.temporal import BEVMemory

GRID = BEVGrid((-8.0, 8.0, 1.0), (-4.0, 4.0, 1.0))  # 8 x 16


def _pose(x=0.0, yaw=0.0) -> torch.Tensor:
    rot = rotation_from_euler(*(torch.tensor(v, dtype=torch.float64) for v in (yaw, 0.0, 0.0)))
    return make_transform(rot, torch.tensor([x, 0.0, 0.0], dtype=torch.float64))[None]


@pytest.fixture(params=["convgru", "concat"])
def memory(request):
    torch.manual_seed(0)
    return BEVMemory(4, GRID, request.param).eval()


def _clip(t=4, b=2):
    g = torch.Generator().manual_seed(1)
    xs = torch.randn(b, t, 4, *GRID.shape, generator=g)
    poses = [torch.cat([_pose(0.7 * k, 0.05 * k)] * b) for k in range(t)]
    rel = torch.stack([flat_relative_pose(poses[max(k - 1, 0)], poses[k]).float() for k in range(t)], 1)
    return xs, rel


def test_streaming_frame_by_frame_equals_the_clip_forward(memory):
    xs, rel = _clip()
    reset = torch.zeros(2, 4, dtype=torch.bool)
    with torch.no_grad():
        clip = memory.clip(xs, rel, reset)
        state, streamed = None, []
        for t in range(4):
            state = memory(xs[:, t], state, rel[:, t] if t else None, reset[:, t] if t else None)
            streamed.append(state)
    assert torch.allclose(torch.stack(streamed, 1), clip, atol=1e-6)
    assert not torch.allclose(clip[:, 1], memory(xs[:, 1], None, None))  # the memory matters


def test_a_reset_forgets_exactly_that_batch_item(memory):
    xs, rel = _clip()
    with torch.no_grad():
        state = memory(xs[:, 0], None, None)
        reset = torch.tensor([True, False])
        out = memory(xs[:, 1], state, rel[:, 1], reset)
        fresh = memory(xs[:, 1], None, None)
    assert torch.allclose(out[0], fresh[0], atol=1e-6) and not torch.allclose(out[1], fresh[1])


def test_cells_the_previous_grid_never_saw_take_the_new_features_only():
    torch.manual_seed(0)
    mem = BEVMemory(4, GRID, "convgru").eval()
    xs, _ = _clip(2)
    rel = flat_relative_pose(torch.cat([_pose(0.0)] * 2), torch.cat([_pose(3.0)] * 2)).float()  # 3 cells ahead
    with torch.no_grad():
        out = mem(xs[:, 1], mem(xs[:, 0], None, None), rel)
        fresh = mem(xs[:, 1], None, None)
    # the front 3 columns were never seen: they take the candidate, whose 3 x 3 context reaches one
    # column into the remembered cells, so the two beyond that equal a fresh start exactly
    assert torch.allclose(out[..., -2:], fresh[..., -2:], atol=1e-6)
    assert not torch.allclose(out[..., :-3], fresh[..., :-3])
    with pytest.raises(ValueError, match="model.temporal.kind"):
        BEVMemory(4, GRID, "lstm")
