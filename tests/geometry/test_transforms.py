import math

import numpy as np
import torch
from hypothesis import given
from hypothesis import strategies as st

from bimapper.geometry import (
    apply_transform,
    compose,
    invert_transform,
    make_transform,
    quaternion_to_rotation,
    rotation_from_euler,
    rotation_to_quaternion,
)

angles = st.floats(-math.pi, math.pi, allow_nan=False)
coords = st.floats(-100, 100, allow_nan=False)
quats = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1)


def _transform(yaw, pitch, roll, t, dtype=torch.float64):
    rot = rotation_from_euler(*(torch.tensor(a, dtype=dtype) for a in (yaw, pitch, roll)))
    return make_transform(rot, torch.tensor(t, dtype=dtype))


def test_quaternion_hand_values():
    # 90 degrees about z: (cos 45, 0, 0, sin 45) maps x to y.
    c = math.sqrt(0.5)
    rot = quaternion_to_rotation(torch.tensor([c, 0.0, 0.0, c], dtype=torch.float64))
    assert torch.allclose(rot, torch.tensor([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=torch.float64), atol=1e-12)
    # 180 degrees about x flips y and z.
    rot = quaternion_to_rotation(torch.tensor([0.0, 1.0, 0.0, 0.0]))
    assert torch.allclose(rot, torch.diag(torch.tensor([1.0, -1, -1])))


def test_euler_hand_values():
    yaw90 = rotation_from_euler(torch.tensor(math.pi / 2), torch.tensor(0.0), torch.tensor(0.0))
    assert torch.allclose(yaw90 @ torch.tensor([1.0, 0, 0]), torch.tensor([0.0, 1, 0]), atol=1e-7)
    # positive pitch about +y turns +x towards -z (right-handed)
    pitch = rotation_from_euler(torch.tensor(0.0), torch.tensor(math.pi / 2), torch.tensor(0.0))
    assert torch.allclose(pitch @ torch.tensor([1.0, 0, 0]), torch.tensor([0.0, 0, -1]), atol=1e-7)


def test_apply_hand_values_and_batching():
    t = make_transform(torch.eye(3), torch.tensor([1.0, 2.0, 3.0]))
    pts = torch.tensor([[0.0, 0, 0], [1, 1, 1]])
    assert torch.equal(apply_transform(t, pts), torch.tensor([[1.0, 2, 3], [2, 3, 4]]))
    batch = torch.stack([t, invert_transform(t)])  # (2, 4, 4) against (2, P, 3)
    out = apply_transform(batch, pts.expand(2, 2, 3))
    assert torch.equal(out[1], torch.tensor([[-1.0, -2, -3], [0, -1, -2]]))


@given(quats)
def test_quaternion_gives_rotation_and_round_trips(q):
    for dtype in (torch.float32, torch.float64):
        rot = quaternion_to_rotation(torch.tensor(q, dtype=dtype))
        tol = 1e-5 if dtype == torch.float32 else 1e-12
        assert rot.dtype == dtype
        assert torch.allclose(rot @ rot.T, torch.eye(3, dtype=dtype), atol=tol)
        assert abs(torch.linalg.det(rot).item() - 1) < tol
    q64 = torch.tensor(q, dtype=torch.float64)
    q64 = q64 / q64.norm()
    back = rotation_to_quaternion(quaternion_to_rotation(q64))
    assert torch.allclose(back, q64, atol=1e-9) or torch.allclose(back, -q64, atol=1e-9)  # q and -q: one rotation
    assert back[0] >= 0


@given(angles, angles, angles, coords, coords, coords)
def test_inverse_round_trip(yaw, pitch, roll, x, y, z):
    a_T_b = _transform(yaw, pitch, roll, [x, y, z])
    assert torch.allclose(compose(invert_transform(a_T_b), a_T_b), torch.eye(4, dtype=torch.float64), atol=1e-9)
    assert torch.allclose(compose(a_T_b, invert_transform(a_T_b)), torch.eye(4, dtype=torch.float64), atol=1e-9)


@given(angles, angles, angles, angles, coords, coords)
def test_compose_matches_sequential_application(y1, p1, y2, r2, x, z):
    a_T_b = _transform(y1, p1, 0.0, [x, 0.0, z])
    b_T_c = _transform(y2, 0.0, r2, [z, x, 1.0])
    pts = torch.tensor([[1.0, -2.0, 3.0], [x, z, 0.5]], dtype=torch.float64)
    direct = apply_transform(compose(a_T_b, b_T_c), pts)
    assert torch.allclose(direct, apply_transform(a_T_b, apply_transform(b_T_c, pts)), atol=1e-8)


def test_float32_inputs_stay_float32():
    t = _transform(0.3, 0.1, -0.2, [1, 2, 3], dtype=torch.float32)
    assert invert_transform(t).dtype == torch.float32
    assert apply_transform(t, torch.zeros(5, 3)).dtype == torch.float32
