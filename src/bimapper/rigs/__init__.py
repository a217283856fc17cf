"""Camera rigs: bundled calibration files and the validating loader for user rig files.

A rig is the cameras of a car, in a fixed order, with intrinsics for one image size and
extrinsics ``ego_T_cam``. The JSON schema is in docs/rigs.md. ``load_rig`` accepts a bundled name
(``nuscenes-n015``, ``cam2bev-1_FRLR``) or a path to a user's file in the same schema.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bimapper.errors import BimapperError, RigError
from bimapper.files import check_keys, check_name, read_limited, short
from bimapper.geometry import make_transform, quaternion_to_rotation, resize_intrinsics

__all__ = [
    "CalibrationWarning",
    "Camera",
    "Rig",
    "bundled_rigs",
    "front_camera",
    "load_rig",
    "rig_from_dict",
    "rig_section",
]

_TOP_KEYS = {"name", "source", "frames", "image_size_hw", "cameras", "bev_ground_truth", "description"}
_CAMERA_KEYS = {
    "name",
    "intrinsics",
    "translation",
    "rotation_wxyz",
    "ego_R_cam",
    "yaw_deg",
    "pitch_deg",
    "roll_deg",
    "yaw_deg_of_optical_axis",
}
_ORTHO_TOL = 1e-5
_QUAT_NORM_TOL = 1e-3
_YAW_TOL_DEG = 0.05


@dataclass(frozen=True, eq=False)
class Camera:
    """One camera: ``intrinsics`` (3, 3) for the rig's image size, ``ego_T_cam`` (4, 4), float64."""

    name: str
    intrinsics: np.ndarray
    ego_T_cam: np.ndarray

    @property
    def optical_axis_yaw_deg(self) -> float:
        """Yaw of the optical axis (camera +z) in the ego frame, degrees (0 = forward, 90 = left)."""
        axis = self.ego_T_cam[:3, 2]
        return math.degrees(math.atan2(axis[1], axis[0]))


@dataclass(frozen=True, eq=False)
class Rig:
    """An ordered set of cameras with calibration for images of ``image_size_hw`` = (H, W)."""

    name: str
    image_size_hw: tuple[int, int]
    cameras: tuple[Camera, ...]

    @property
    def camera_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cameras)

    def __len__(self) -> int:
        return len(self.cameras)

    def intrinsics(self, dtype: torch.dtype = torch.float32) -> torch.Tensor:
        """``(N, 3, 3)`` K of every camera for ``image_size_hw``."""
        return torch.tensor(np.stack([c.intrinsics for c in self.cameras]), dtype=dtype)

    def ego_T_cam(self, dtype: torch.dtype = torch.float32) -> torch.Tensor:
        """``(N, 4, 4)`` camera -> ego of every camera."""
        return torch.tensor(np.stack([c.ego_T_cam for c in self.cameras]), dtype=dtype)

    def resized(self, size_hw: tuple[int, int]) -> Rig:
        """The same rig for images resized to ``size_hw`` (K updated, extrinsics unchanged)."""
        k = resize_intrinsics(self.intrinsics(torch.float64), self.image_size_hw, size_hw).numpy()
        cams = tuple(Camera(c.name, k[i], c.ego_T_cam) for i, c in enumerate(self.cameras))
        return Rig(self.name, (int(size_hw[0]), int(size_hw[1])), cams)

    def describe(self) -> str:
        """A table of the rig: image size, and per camera its optical-axis yaw, position and focal lengths."""
        h, w = self.image_size_hw
        lines = [
            f"rig {self.name}: {len(self)} cameras, images {w} x {h} px (W x H)",
            f"{'camera':<18}{'yaw deg':>9}{'x m':>8}{'y m':>8}{'z m':>8}{'fx px':>10}{'fy px':>10}",
        ]
        for cam in self.cameras:
            x, y, z = cam.ego_T_cam[:3, 3]
            lines.append(
                f"{cam.name:<18}{cam.optical_axis_yaw_deg:>9.2f}{x:>8.3f}{y:>8.3f}{z:>8.3f}"
                f"{cam.intrinsics[0, 0]:>10.2f}{cam.intrinsics[1, 1]:>10.2f}"
            )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """The rig in the JSON schema of docs/rigs.md (``rig_from_dict`` reads it back)."""
        return {
            "name": self.name,
            "image_size_hw": list(self.image_size_hw),
            "cameras": [
                {
                    "name": c.name,
                    "intrinsics": c.intrinsics.tolist(),
                    "translation": c.ego_T_cam[:3, 3].tolist(),
                    "ego_R_cam": c.ego_T_cam[:3, :3].tolist(),
                }
                for c in self.cameras
            ],
        }


def front_camera(names: list[str] | tuple[str, ...]) -> int:
    """Index of the forward camera in ``names``: a name with FRONT and neither LEFT nor RIGHT, else 0."""
    for k, n in enumerate(names):
        up = n.upper()
        if "FRONT" in up and "LEFT" not in up and "RIGHT" not in up:
            return k
    return 0


def bundled_rigs() -> list[str]:
    """Names of the rigs shipped with the package."""
    return sorted(p.name[:-5] for p in resources.files(__name__).iterdir() if p.name.endswith(".json"))


def _read_rig(name_or_path: str | Path) -> tuple[str, str, Any]:
    """(source description, default name, parsed JSON) of a bundled rig name or a rig JSON path."""
    text = str(name_or_path)
    if text in bundled_rigs():
        source = f"bundled rig '{text}'"
        raw = resources.files(__name__).joinpath(f"{text}.json").read_text()
    else:
        path = Path(text)
        if not path.is_file():
            raise RigError(f"rig '{text}': no such file, and not a bundled rig (bundled: {', '.join(bundled_rigs())})")
        try:
            source, raw = str(path), read_limited(path, "rig file")
        except BimapperError as exc:
            raise RigError(f"{exc}; a rig file is JSON (docs/rigs.md)") from None
    try:
        data = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise RigError(f"{source}: not valid JSON ({exc})") from exc
    return source, (text if text in bundled_rigs() else Path(text).stem), data


def load_rig(name_or_path: str | Path) -> Rig:
    """Load and validate a rig: a bundled name (see :func:`bundled_rigs`) or a JSON file path."""
    source, default_name, data = _read_rig(name_or_path)
    return rig_from_dict(data, source=source, default_name=default_name)


def rig_section(name_or_path: str | Path, key: str) -> tuple[str, Any]:
    """(source, value) of an extra top-level section of a rig file (e.g. ``bev_ground_truth``)."""
    source, _, data = _read_rig(name_or_path)
    if not isinstance(data, dict) or key not in data:
        raise RigError(f"{source}: no '{key}' section")
    return source, data[key]


def _matrix(value: Any, shape: tuple[int, ...], where: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise RigError(f"{where}: expected numbers of shape {shape}, got {short(value)}") from exc
    if arr.shape != shape:
        raise RigError(f"{where}: expected shape {shape}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise RigError(f"{where}: values must be finite, got {arr.tolist()}")
    return arr


def _camera(entry: Any, where: str) -> Camera:
    if not isinstance(entry, dict):
        raise RigError(f"{where}: expected an object, got {type(entry).__name__}")
    name = entry.get("name")
    if not isinstance(name, str) or not name:
        raise RigError(f"{where}: 'name' must be a non-empty string")
    check_name(name, f"{where}.name (camera names become image file names)", RigError)
    where = f"{where} ('{name}')"
    check_keys(entry, _CAMERA_KEYS, where, RigError, required=("intrinsics", "translation"), noun="field")
    k = _matrix(entry["intrinsics"], (3, 3), f"{where}.intrinsics")
    if k[0, 0] <= 0 or k[1, 1] <= 0 or not np.allclose(k[2], [0, 0, 1]) or k[1, 0] != 0:
        raise RigError(
            f"{where}.intrinsics: expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, got {k.tolist()}"
        )
    t = _matrix(entry["translation"], (3,), f"{where}.translation")
    rot = _rotation(entry, where)
    ego_T_cam = make_transform(torch.from_numpy(rot), torch.from_numpy(t)).numpy()
    cam = Camera(name, k, ego_T_cam)
    for key in ("yaw_deg", "yaw_deg_of_optical_axis"):
        if key in entry:
            stated = entry[key]
            if isinstance(stated, bool) or not isinstance(stated, (int, float)) or not math.isfinite(stated):
                raise RigError(f"{where}.{key}: expected a finite number of degrees, got {short(stated)}")
            diff = (cam.optical_axis_yaw_deg - stated + 180) % 360 - 180
            if abs(diff) > _YAW_TOL_DEG:
                raise RigError(
                    f"{where}.{key}: states {stated} deg but the rotation's optical axis has yaw "
                    f"{cam.optical_axis_yaw_deg:.3f} deg"
                )
    return cam


def _rotation(entry: dict, where: str) -> np.ndarray:
    rot = None
    if "rotation_wxyz" in entry:
        q = _matrix(entry["rotation_wxyz"], (4,), f"{where}.rotation_wxyz")
        if abs(np.linalg.norm(q) - 1) > _QUAT_NORM_TOL:
            raise RigError(f"{where}.rotation_wxyz: not a unit quaternion (norm {np.linalg.norm(q):.6f})")
        rot = quaternion_to_rotation(torch.from_numpy(q)).numpy()
    if "ego_R_cam" in entry:
        r = _matrix(entry["ego_R_cam"], (3, 3), f"{where}.ego_R_cam")
        if np.abs(r @ r.T - np.eye(3)).max() > _ORTHO_TOL or np.linalg.det(r) < 0:
            raise RigError(f"{where}.ego_R_cam: not a rotation (orthonormal with determinant +1): {r.tolist()}")
        if rot is not None and np.abs(rot - r).max() > _ORTHO_TOL:
            raise RigError(
                f"{where}: rotation_wxyz and ego_R_cam disagree (max difference {np.abs(rot - r).max():.2e})"
            )
        rot = r
    if rot is None:
        raise RigError(f"{where}: give the camera -> ego rotation as 'rotation_wxyz' or 'ego_R_cam'")
    return rot


def rig_from_dict(data: Any, source: str = "rig", default_name: str = "rig") -> Rig:
    """Validate a rig in the JSON schema of docs/rigs.md; errors name ``source``, camera and field."""
    if not isinstance(data, dict):
        raise RigError(f"{source}: expected a JSON object at the top level")
    check_keys(data, _TOP_KEYS, source, RigError, noun="field")
    if "image_size_hw" not in data or "cameras" not in data:
        raise RigError(f"{source}: needs 'image_size_hw' [H, W] and 'cameras' [...]")
    size = data["image_size_hw"]
    if not (
        isinstance(size, list)
        and len(size) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)
    ):
        raise RigError(f"{source}.image_size_hw: expected two positive integers [H, W], got {short(size)}")
    cams = data["cameras"]
    if not isinstance(cams, list) or not cams:
        raise RigError(f"{source}.cameras: expected a non-empty list of cameras")
    cameras = tuple(_camera(c, f"{source}: cameras[{i}]") for i, c in enumerate(cams))
    names = [c.name for c in cameras]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise RigError(f"{source}.cameras: duplicate camera name(s) {dupes}")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise RigError(f"{source}.name: must be a non-empty string")
    check_name(name, f"{source}.name", RigError)
    for i, cam in enumerate(cameras):
        _warn_if_implausible(cam, (size[0], size[1]), f"{source}: cameras[{i}] ({cam.name})")
    return Rig(name, (size[0], size[1]), cameras)


class CalibrationWarning(UserWarning):
    """A calibration that is valid but unlikely to be what was meant (a unit or size mix-up)."""


def _warn_if_implausible(cam: Camera, size_hw: tuple[int, int], where: str) -> None:
    """Warn about values a real rig does not have: usually K for another image size, or millimetres."""
    h, w = size_hw
    fx, fy, cx, cy = cam.intrinsics[0, 0], cam.intrinsics[1, 1], cam.intrinsics[0, 2], cam.intrinsics[1, 2]
    problems = []
    if not (0.1 * w <= fx <= 20 * w and 0.1 * w <= fy <= 20 * w):
        problems.append(f"focal length ({fx:.1f}, {fy:.1f}) px is far from the image width {w} px")
    if not (-0.5 * w <= cx <= 1.5 * w and -0.5 * h <= cy <= 1.5 * h):
        problems.append(f"principal point ({cx:.1f}, {cy:.1f}) lies far outside the {w} x {h} image")
    dist = float(np.linalg.norm(cam.ego_T_cam[:3, 3]))
    if dist > 100:
        problems.append(f"the camera is {dist:.1f} m from the ego origin (translation in metres?)")
    if problems:
        warnings.warn(f"{where}: implausible calibration: {'; '.join(problems)}", CalibrationWarning, stacklevel=3)
