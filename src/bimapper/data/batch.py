"""The batch schema (SPEC section 2): one dict layout for every dataset, model, loss and metric.

A *sample* is a dict of tensors without the batch axis plus ``meta``; :func:`collate` stacks
samples into a *batch* with a leading ``B``. Shapes use named axes (``N`` cameras, ``H x W``
model input, ``Hs x Ws`` IPM source, ``C`` class channels, ``Y x X`` BEV grid, ``Xc x Zc``
camera-plane grid); one name must mean one size throughout a batch.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from bimapper.errors import BatchError

__all__ = ["FieldSpec", "SCHEMA", "META_KEYS", "check_calibration", "validate", "collate", "to_device"]

IMAGES = "images"
INTRINSICS = "intrinsics"
EGO_T_CAM = "ego_T_cam"
EGO_POSE = "ego_pose"
IMAGES_IPM = "images_ipm"
INTRINSICS_IPM = "intrinsics_ipm"
BEV_GT = "bev_gt"
BEV_VALID = "bev_valid"
CAMPLANE_GT = "camplane_gt"
CAMPLANE_VALID = "camplane_valid"
BEV_INSTANCE = "bev_instance"
BEV_DIRECTION = "bev_direction"
META = "meta"


@dataclass(frozen=True)
class FieldSpec:
    """One tensor of a sample: axes (names or fixed sizes, no batch axis), dtype family, doc."""

    dims: tuple[str | int, ...]
    dtype: str  # "uint8" | "int" | "float" | "bool" | "onehot" (uint8, bool or float holding 0/1)
    required: bool
    doc: str


SCHEMA: dict[str, FieldSpec] = {
    IMAGES: FieldSpec(("N", 3, "H", "W"), "uint8", True, "camera images, RGB, rig camera order"),
    INTRINSICS: FieldSpec(("N", 3, 3), "float", True, "K of `images` (updated with every resize/crop)"),
    EGO_T_CAM: FieldSpec(("N", 4, 4), "float", True, "camera -> ego extrinsics"),
    EGO_POSE: FieldSpec((4, 4), "float", True, "global_T_ego of the sample"),
    IMAGES_IPM: FieldSpec(("N", 3, "Hs", "Ws"), "uint8", False, "higher-resolution IPM source images"),
    INTRINSICS_IPM: FieldSpec(("N", 3, 3), "float", False, "K of `images_ipm`"),
    BEV_GT: FieldSpec(("C", "Y", "X"), "onehot", False, "one-hot BEV ground truth, channel 0 first"),
    BEV_VALID: FieldSpec(("Y", "X"), "bool", False, "BEV cells that count in losses and metrics"),
    CAMPLANE_GT: FieldSpec(("N", "C", "Xc", "Zc"), "float", False, "soft camera-plane ground truth (ASL)"),
    CAMPLANE_VALID: FieldSpec(("N", "Xc", "Zc"), "bool", False, "camera-plane cells inside the mapped area"),
    BEV_INSTANCE: FieldSpec(("Y", "X"), "int", False, "map instance id per BEV cell (0 none; vector heads)"),
    BEV_DIRECTION: FieldSpec(("Y", "X"), "uint8", False, "forward direction bin 1..bins per cell (0 none)"),
}
META_KEYS = ("sample_token", "map_id", "camera_names", "dataset")
_PAIRED = (
    (IMAGES_IPM, INTRINSICS_IPM),
    (BEV_GT, BEV_VALID),
    (CAMPLANE_GT, CAMPLANE_VALID),
    (BEV_INSTANCE, BEV_DIRECTION),
)


def _dtype_ok(t: torch.Tensor, family: str) -> bool:
    if family == "uint8":
        return t.dtype == torch.uint8
    if family == "float":
        return t.is_floating_point()
    if family == "bool":
        return t.dtype == torch.bool
    if family == "int":
        return t.dtype in (torch.int32, torch.int64)
    return t.dtype in (torch.uint8, torch.bool) or t.is_floating_point()


def validate(data: Mapping[str, Any], batched: bool = True) -> dict[str, int]:
    """Check a batch (or a sample with ``batched=False``) against :data:`SCHEMA`.

    Returns the size of every named axis (``{"B": 4, "N": 6, "H": 128, ...}``); raises
    ``BatchError`` naming the key for a missing, unknown, mis-shaped or mis-typed entry.
    """
    unknown = sorted(set(data) - set(SCHEMA) - {META})
    if unknown:
        raise BatchError(f"unknown batch key(s) {unknown}; the schema has {sorted(SCHEMA)} and '{META}'")
    for a, b in _PAIRED:
        if (a in data) != (b in data):
            raise BatchError(f"'{a}' and '{b}' come together; got only '{a if a in data else b}'")
    sizes: dict[str, int] = {}
    lead: tuple[str | int, ...] = ("B",) if batched else ()
    for key, spec in SCHEMA.items():
        if key not in data:
            if spec.required:
                raise BatchError(f"missing required batch key '{key}' {lead + spec.dims}")
            continue
        value = data[key]
        if not isinstance(value, torch.Tensor):
            raise BatchError(f"'{key}': expected a torch.Tensor, got {type(value).__name__}")
        dims = lead + spec.dims
        if value.dim() != len(dims):
            raise BatchError(f"'{key}': expected {len(dims)} axes {dims}, got shape {tuple(value.shape)}")
        for name, size in zip(dims, value.shape, strict=True):
            expected = name if isinstance(name, int) else sizes.setdefault(name, size)
            if size != expected:
                raise BatchError(
                    f"'{key}': axis {name} is {size} but {expected} elsewhere in the batch (shape {tuple(value.shape)})"
                )
        if not _dtype_ok(value, spec.dtype):
            raise BatchError(f"'{key}': expected dtype {spec.dtype}, got {value.dtype}")
    meta = data.get(META)
    metas = meta if batched else [meta]
    if meta is not None:
        if batched and (not isinstance(meta, list) or len(meta) != sizes["B"]):
            raise BatchError(f"'{META}': expected a list of {sizes['B']} dicts (one per sample)")
        for m in metas:
            missing = [k for k in META_KEYS if not isinstance(m, Mapping) or k not in m]
            if missing:
                raise BatchError(f"'{META}': missing key(s) {missing}; required: {list(META_KEYS)}")
            if len(m["camera_names"]) != sizes["N"]:
                raise BatchError(f"'{META}': {len(m['camera_names'])} camera names for N = {sizes['N']} cameras")
    return sizes


def collate(samples: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Stack samples into a batch: tensors (or numpy arrays) gain axis B, ``meta`` becomes a list.

    Every sample must carry the same keys; the result is validated against the schema.
    """
    if not samples:
        raise BatchError("collate: no samples")
    keys = set(samples[0])
    for i, s in enumerate(samples):
        if set(s) != keys:
            raise BatchError(f"collate: sample {i} has keys {sorted(s)}, sample 0 has {sorted(keys)}")
    batch: dict[str, Any] = {}
    for key in samples[0]:
        if key == META:
            batch[key] = [dict(s[key]) for s in samples]
            continue
        values = [torch.from_numpy(v) if isinstance(v, np.ndarray) else v for v in (s[key] for s in samples)]
        try:
            batch[key] = torch.stack(values)
        except (RuntimeError, TypeError) as exc:
            shapes = [tuple(getattr(v, "shape", ())) for v in values]
            raise BatchError(f"collate: cannot stack '{key}' with shapes {shapes}: {exc}") from exc
    validate(batch, batched=True)
    return batch


def to_device(batch: Mapping[str, Any], device: torch.device | str) -> dict[str, Any]:
    """Move every tensor of a batch to ``device`` (non-blocking); ``meta`` is left as it is."""
    return {k: v.to(device, non_blocking=True) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}


_ROTATION_TOL = 1e-3  # float32 calibration: orthonormal to this


def check_calibration(batch_size: int, cameras: int, intrinsics: Any, ego_T_cam: Any) -> None:
    """Refuse calibration that a model would turn into silent nonsense: ``intrinsics (B, N, 3, 3)`` and
    ``ego_T_cam (B, N, 4, 4)`` of the images' ``B`` and ``N``, finite, K of the form [[fx, s, cx],
    [0, fy, cy], [0, 0, 1]] with fx, fy > 0, and rigid transforms (a rotation, last row 0 0 0 1).
    ``BatchError`` names the input, the sample and the camera. Used by every inference path (the
    PyTorch :class:`~bimapper.engine.predict.Predictor` and the ONNX runtime one) with the same messages."""
    arrays = {}
    for key, value, tail in ((INTRINSICS, intrinsics, (3, 3)), (EGO_T_CAM, ego_T_cam, (4, 4))):
        arr = value.detach().cpu().double().numpy() if isinstance(value, torch.Tensor) else np.asarray(value)
        want = (batch_size, cameras, *tail)
        if arr.shape != want:
            raise BatchError(
                f"'{key}': expected shape (B, N, {tail[0]}, {tail[1]}) = {want} for the images, got {arr.shape}"
            )
        if not np.issubdtype(arr.dtype, np.number) or not np.isfinite(arr).all():
            raise BatchError(f"'{key}': values must be finite numbers")
        arrays[key] = arr.astype(np.float64)
    k, t = arrays[INTRINSICS], arrays[EGO_T_CAM]
    bad_k = (
        (k[..., 0, 0] <= 0)
        | (k[..., 1, 1] <= 0)
        | (np.abs(k[..., 1, 0]) > 0)
        | (np.abs(k[..., 2, :] - [0, 0, 1]).max(-1) > 1e-6)
    )
    rot = t[..., :3, :3]
    ortho = np.abs(rot @ np.swapaxes(rot, -1, -2) - np.eye(3)).max((-1, -2))
    bad_t = (ortho > _ROTATION_TOL) | (np.linalg.det(rot) < 0) | (np.abs(t[..., 3, :] - [0, 0, 0, 1]).max(-1) > 1e-6)
    for key, bad, form in (
        (INTRINSICS, bad_k, "[[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0"),
        (EGO_T_CAM, bad_t, "a rigid transform (rotation, translation; last row 0 0 0 1)"),
    ):
        if bad.any():
            b, n = (int(i) for i in np.argwhere(bad)[0])
            raise BatchError(f"'{key}': sample {b}, camera {n} is not {form}: {arrays[key][b, n].round(4).tolist()}")
