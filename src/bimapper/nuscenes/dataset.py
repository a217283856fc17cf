"""nuScenes samples in the batch schema, through the official devkit (SPEC section 7).

Per keyframe sample: the rig's cameras (paper order: FRONT_LEFT, FRONT, FRONT_RIGHT, BACK_LEFT,
BACK, BACK_RIGHT) from their keyframe ``sample_data``, each with its own ``calibrated_sensor``
(``ego_T_cam``, K); the ego pose (``global_T_ego``) of the LIDAR_TOP keyframe, as HDMapNet; images
resized (1600 x 900 -> ``data.image_size_hw``, aspect not kept, area filter) with K rescaled in the
same step. No lidar is loaded. ``meta['map_id']`` is the log location, which
:func:`bimapper.nuscenes.nuscenes_map` turns into the map source.

The devkit is used in ``__init__`` only: the dataset keeps plain arrays and file names, so it
pickles cheaply into DataLoader workers.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from bimapper.config import Config
from bimapper.data.images import read_rgb
from bimapper.errors import ConfigError, DatasetError
from bimapper.geometry import make_transform, quaternion_to_rotation, resize_intrinsics
from bimapper.nuscenes.checks import check_dataroot, check_map_expansion, check_split, open_devkit
from bimapper.rigs import load_rig

__all__ = ["NuScenesDataset", "pose_matrix", "read_image"]


def pose_matrix(rotation_wxyz: list[float], translation: list[float]) -> np.ndarray:
    """``(4, 4)`` float64 transform of a devkit record (``rotation`` as w, x, y, z; ``translation``)."""
    q = torch.tensor(rotation_wxyz, dtype=torch.float64)
    return make_transform(quaternion_to_rotation(q / q.norm()), torch.tensor(translation, dtype=torch.float64)).numpy()


def read_image(path: Path, sizes_hw: list[tuple[int, int]], expected_hw: tuple[int, int]) -> list[np.ndarray]:
    """``(3, H, W)`` uint8 RGB of ``path`` at each of ``sizes_hw`` (decoded once; the native size is
    not resampled); errors name the file."""
    rgb = read_rgb(path, "nuScenes image")
    if rgb.shape[:2] != tuple(expected_hw):
        raise DatasetError(
            f"nuScenes image {path} is {rgb.shape[1]} x {rgb.shape[0]}, its sample_data says "
            f"{expected_hw[1]} x {expected_hw[0]}"
        )
    out = []
    for h, w in sizes_hw:
        img = rgb
        if (h, w) != rgb.shape[:2]:
            shrink = h < rgb.shape[0] and w < rgb.shape[1]
            img = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
        out.append(np.ascontiguousarray(img.transpose(2, 0, 1)))
    return out


class NuScenesDataset(Dataset):
    """Split ``split`` (train / val / test, mapped by ``data.nuscenes.splits`` to a devkit split)."""

    def __init__(self, cfg: Config, split: str) -> None:
        from nuscenes.utils.splits import create_splits_scenes

        nc = cfg.data.nuscenes
        if split not in nc.splits:
            raise ConfigError(f"data.nuscenes.splits: no entry for split '{split}' (entries: {', '.join(nc.splits)})")
        self.cfg, self.split, self.devkit_split = cfg, split, nc.splits[split]
        self.root = check_dataroot(cfg.data.root, nc.version)
        check_split(self.devkit_split, nc.version)
        self.cameras = load_rig(cfg.data.rig).camera_names
        nusc = open_devkit(self.root, nc.version)
        names = set(create_splits_scenes()[self.devkit_split])
        scenes = [s for s in nusc.scene if s["name"] in names]
        if not scenes:
            raise DatasetError(f"nuScenes {nc.version} in {self.root} has no scene of split '{self.devkit_split}'")
        self.records = [rec for scene in scenes for rec in self._scene_records(nusc, scene)]
        check_map_expansion(self.root, sorted({r["meta"]["map_id"] for r in self.records}))
        if nc.check_files:
            self._check_files()

    def _scene_records(self, nusc, scene: dict) -> list[dict[str, Any]]:
        location = nusc.get("log", scene["log_token"])["location"]
        out, token, frame = [], scene["first_sample_token"], 0
        while token:
            sample = nusc.get("sample", token)
            missing = [c for c in (*self.cameras, "LIDAR_TOP") if c not in sample["data"]]
            if missing:
                raise DatasetError(f"nuScenes sample {token} (scene {scene['name']}) has no keyframe for {missing}")
            lidar = nusc.get("sample_data", sample["data"]["LIDAR_TOP"])
            pose = nusc.get("ego_pose", lidar["ego_pose_token"])
            files, k, ego_T_cam, sizes = [], [], [], []
            for cam in self.cameras:
                sd = nusc.get("sample_data", sample["data"][cam])
                cs = nusc.get("calibrated_sensor", sd["calibrated_sensor_token"])
                files.append(sd["filename"])
                k.append(np.array(cs["camera_intrinsic"], np.float64).reshape(3, 3))
                ego_T_cam.append(pose_matrix(cs["rotation"], cs["translation"]))
                sizes.append((int(sd["height"]), int(sd["width"])))
            out.append(
                {
                    "files": files,
                    "intrinsics": np.stack(k),
                    "ego_T_cam": np.stack(ego_T_cam),
                    "sizes": sizes,
                    "ego_pose": pose_matrix(pose["rotation"], pose["translation"]),
                    "meta": {
                        "sample_token": token,
                        "map_id": location,
                        "camera_names": list(self.cameras),
                        "dataset": "nuscenes",
                        "split": self.split,
                        "scene": scene["name"],
                        "frame": frame,
                        "timestamp": sample["timestamp"] * 1e-6,  # seconds (the devkit's microseconds)
                    },
                }
            )
            token, frame = sample["next"], frame + 1
        return out

    def _check_files(self) -> None:
        missing = [self.root / f for r in self.records for f in r["files"] if not (self.root / f).is_file()]
        if missing:
            raise DatasetError(
                f"nuScenes split '{self.devkit_split}': {len(missing)} camera image(s) missing, first {missing[0]} "
                "(unpack every blob of the version, or set data.nuscenes.check_files=false to fail per sample)"
            )

    def __len__(self) -> int:
        return len(self.records)

    def _intrinsics(self, rec: dict[str, Any], size_hw: tuple[int, int]) -> np.ndarray:
        k = [
            resize_intrinsics(torch.from_numpy(rec["intrinsics"][i]), rec["sizes"][i], size_hw).numpy()
            for i in range(len(self.cameras))
        ]
        return np.stack(k).astype(np.float32)

    def sample_geometry(self, i: int) -> dict[str, Any]:
        """Item ``i`` without images: ``intrinsics``, ``ego_T_cam``, ``ego_pose`` (tensors) and ``meta``."""
        rec = self.records[i]
        return {
            "intrinsics": torch.from_numpy(self._intrinsics(rec, self.cfg.data.image_size_hw)),
            "ego_T_cam": torch.from_numpy(rec["ego_T_cam"].astype(np.float32)),
            "ego_pose": torch.from_numpy(rec["ego_pose"].copy()),
            "meta": dict(rec["meta"]),
        }

    def __getitem__(self, i: int) -> dict[str, Any]:
        if not 0 <= i < len(self):
            raise IndexError(f"nuScenes {self.split}: index {i} out of range 0..{len(self) - 1}")
        rec = self.records[i]
        sample = self.sample_geometry(i)
        paths = [self.root / f for f in rec["files"]]

        ipm = self.cfg.data.nuscenes.ipm_size_hw
        sizes = [self.cfg.data.image_size_hw] + ([ipm] if ipm is not None else [])
        per_camera = [read_image(p, sizes, s) for p, s in zip(paths, rec["sizes"], strict=True)]
        sample["images"] = torch.from_numpy(np.stack([imgs[0] for imgs in per_camera]))
        if ipm is not None:
            sample["images_ipm"] = torch.from_numpy(np.stack([imgs[1] for imgs in per_camera]))
            sample["intrinsics_ipm"] = torch.from_numpy(self._intrinsics(rec, ipm))
        return sample
