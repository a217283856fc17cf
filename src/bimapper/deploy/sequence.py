"""A recorded drive of the user's own vehicle, for ``bimapper predict --sequence``: one JSON file that
names the calibration and, per frame, one image per camera, the ego pose and the time, so a temporal
model (``model.temporal``) carries its memory through frames no dataset holds (docs/training.md, 'A recorded drive').

    {
      "calibration": "my-car.json",           # the rig schema (docs/rigs.md); relative to this file
      "frames": [
        {"images": ["000/front.jpg", "000/front_left.jpg", ...],  # the rig's camera order
         "global_T_ego": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
         "timestamp": 0.0},                    # seconds; optional, all frames or none
        ...
      ]
    }

``global_T_ego (4, 4)`` maps the ego frame (x forward, y left, z up; docs/conventions.md) into any
fixed world frame, as the batch's ``ego_pose``; only poses relative to each other are used. Frames are
streamed in file order; the memory restarts where the ego moved more than ``model.temporal.max_jump_m``
or more than ``max_gap_s`` passed between two timestamps, as on a dataset.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bimapper.errors import ConfigError
from bimapper.files import check_keys, read_json, short
from bimapper.rigs import Rig, load_rig

__all__ = ["DriveFrame", "RecordedDrive", "load_sequence"]

_TOP_KEYS = {"calibration", "frames"}
_FRAME_KEYS = {"images", "global_T_ego", "timestamp"}


@dataclass(frozen=True)
class DriveFrame:
    """One frame: image files in the rig's camera order, ``global_T_ego (4, 4)``, seconds or None."""

    images: tuple[Path, ...]
    global_T_ego: np.ndarray
    timestamp: float | None


@dataclass(frozen=True)
class RecordedDrive:
    path: Path
    rig: Rig
    frames: tuple[DriveFrame, ...]


def _pose(value: Any, where: str) -> np.ndarray:
    try:
        pose = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: expected a 4 x 4 matrix of numbers, got {short(value)}") from None
    if pose.shape != (4, 4):
        raise ConfigError(f"{where}: expected a 4 x 4 matrix, got shape {pose.shape}")
    if not np.isfinite(pose).all():
        raise ConfigError(f"{where}: values must be finite, got {pose.tolist()}")
    rot = pose[:3, :3]
    if not np.allclose(pose[3], [0, 0, 0, 1]) or not np.allclose(rot.T @ rot, np.eye(3), atol=1e-3):
        raise ConfigError(f"{where}: expected a rigid transform (orthonormal rotation, last row 0 0 0 1)")
    if np.linalg.det(rot) < 0:
        raise ConfigError(f"{where}: the rotation is a reflection (determinant < 0)")
    return pose


def _frame(entry: Any, where: str, folder: Path, rig: Rig) -> DriveFrame:
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}: expected an object with {sorted(_FRAME_KEYS)}, got {short(entry)}")
    check_keys(entry, _FRAME_KEYS, where, ConfigError, required=("images", "global_T_ego"))
    images = entry["images"]
    if not isinstance(images, list) or not all(isinstance(p, str) for p in images):
        raise ConfigError(f"{where}.images: expected a list of file names, got {short(images)}")
    if len(images) != len(rig):
        raise ConfigError(f"{where}.images: {len(images)} files for {len(rig)} cameras ({', '.join(rig.camera_names)})")
    paths = tuple(folder / p for p in images)
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        raise ConfigError(f"{where}.images: no such file: {', '.join(missing)}")
    stamp = entry.get("timestamp")
    if stamp is not None and (isinstance(stamp, bool) or not isinstance(stamp, (int, float)) or not np.isfinite(stamp)):
        raise ConfigError(f"{where}.timestamp: expected seconds (a finite number), got {short(stamp)}")
    return DriveFrame(paths, _pose(entry["global_T_ego"], f"{where}.global_T_ego"), stamp)


def load_sequence(path: str | Path) -> RecordedDrive:
    """Read and check a drive file (every image must exist, before anything is predicted)."""
    path = Path(path)
    data = read_json(path, "sequence file", " (its format: docs/training.md, 'A recorded drive')")
    check_keys(data, _TOP_KEYS, str(path), ConfigError)
    if not isinstance(data.get("calibration"), str):
        raise ConfigError(
            f"{path}.calibration: expected the path of a calibration JSON, got {short(data.get('calibration'))}"
        )
    frames = data.get("frames")
    if not isinstance(frames, list) or not frames:
        raise ConfigError(f"{path}.frames: expected a non-empty list of frames, got {short(frames)}")
    rig = load_rig(path.parent / data["calibration"])
    drive = tuple(_frame(f, f"{path}.frames[{i}]", path.parent, rig) for i, f in enumerate(frames))
    stamps = [f.timestamp for f in drive]
    if any(s is None for s in stamps) and not all(s is None for s in stamps):
        raise ConfigError(f"{path}.frames: a timestamp on every frame or on none")
    bad = [i for i in range(1, len(stamps)) if stamps[i] is not None and stamps[i] <= stamps[i - 1]]
    if bad:
        raise ConfigError(
            f"{path}.frames[{bad[0]}].timestamp: {stamps[bad[0]]} is not after the previous frame's "
            f"{stamps[bad[0] - 1]} (frames are streamed in file order)"
        )
    return RecordedDrive(path, rig, drive)
