"""The Cam2BEV 1_FRLR dataset: 4 colour-coded semantic camera images in, road / vehicle / static out.

Layout: ``ROOT/{train,val}/{front,rear,left,right}/NAME.png`` and ``ROOT/{train,val}/<labels>/NAME.png``
(``data.cam2bev.labels``: ``bev+occlusion`` or ``bev``), samples paired by identical file names.
Camera folders are the rig's camera names (``cam2bev-1_FRLR``). Inputs (964 x 604) are resized to
``data.image_size_hw`` with an area filter, K updated in the same step; labels are decoded by exact
palette lookup and sampled at the BEV grid's cell centres (never interpolated; for the protocol grid
this is the crop to rows 61..542 + ``INTER_NEAREST_EXACT`` to 256 x 512, rows flipped so that row 0 is
ego right). Camera-plane ASL targets come from the full-extent label. The dataset attaches its own
targets (no map ground truth).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from bimapper.cam2bev.labels import LabelGeometry, label_camplane, label_to_grid
from bimapper.cam2bev.palette import OCCLUDED, decode_label
from bimapper.config import Config
from bimapper.data.classes import CLASS_SETS, get_class_set
from bimapper.data.images import read_rgb
from bimapper.errors import ConfigError, DatasetError
from bimapper.rigs import load_rig

__all__ = ["Cam2BEVDataset"]


def _pair(folders: dict[str, Path]) -> list[str]:
    """File names present in every folder; differing sets are an error listing the first differences."""
    names = {k: {p.name for p in f.glob("*.png")} for k, f in folders.items()}
    union = set().union(*names.values())
    diffs = [f"{n} missing in {k}/" for n in sorted(union) for k in folders if n not in names[k]]
    if diffs:
        more = f" (and {len(diffs) - 5} more)" if len(diffs) > 5 else ""
        raise DatasetError(f"Cam2BEV folders do not pair by file name: {'; '.join(diffs[:5])}{more}")
    if not union:
        raise DatasetError(f"Cam2BEV: no PNG files in {', '.join(str(f) for f in folders.values())}")
    return sorted(union)


class Cam2BEVDataset(Dataset):
    """Split ``split`` (train / val) of a Cam2BEV 1_FRLR folder, with its targets attached."""

    def __init__(self, cfg: Config, split: str) -> None:
        self.classes = get_class_set(cfg.data.classes)
        if self.classes.protocol != "cam2bev":
            known = [n for n in CLASS_SETS if CLASS_SETS.get(n).protocol == "cam2bev"]
            raise ConfigError(f"data.classes: Cam2BEV labels give {' or '.join(known)}, not '{cfg.data.classes}'")
        if cfg.data.root is None:
            raise DatasetError("data.root: set the Cam2BEV folder (holding train/ and val/)")
        self.cfg, self.split = cfg, split
        # a class set with an (unscored) occluded channel learns it; the others mask occluded cells out
        self.ignore = None if self.classes.ignored else OCCLUDED
        base = Path(cfg.data.root).expanduser() / split
        if not base.is_dir():
            raise DatasetError(f"Cam2BEV split folder {base} does not exist (data.root / split '{split}')")
        self.rig = load_rig(cfg.data.rig)
        self.geom = LabelGeometry.from_rig(cfg.data.rig)
        self.grid, self.plane = cfg.grid.build(), cfg.camplane.asl_grid()
        x0, x1, y0, y1 = self.geom.extent
        gx0, gx1, gy0, gy1 = self.grid.extent
        if gx0 < x0 - 1e-6 or gx1 > x1 + 1e-6 or gy0 < y0 - 1e-6 or gy1 > y1 + 1e-6:
            raise ConfigError(
                f"grid: extent x [{gx0}, {gx1}] y [{gy0}, {gy1}] leaves the Cam2BEV label "
                f"(x [{x0:.4f}, {x1:.4f}], y [{y0:.4f}, {y1:.4f}])"
            )
        self.folders = {c: base / c for c in self.rig.camera_names}
        self.label_folder = base / cfg.data.cam2bev.labels
        for f in (*self.folders.values(), self.label_folder):
            if not f.is_dir():
                raise DatasetError(
                    f"Cam2BEV folder {f} does not exist (cameras {', '.join(self.folders)}, "
                    f"labels data.cam2bev.labels='{cfg.data.cam2bev.labels}')"
                )
        self.names = _pair({**self.folders, "labels": self.label_folder})
        rig = self.rig.resized(cfg.data.image_size_hw)
        self.intrinsics, self.ego_T_cam = rig.intrinsics(), rig.ego_T_cam()

    def __len__(self) -> int:
        return len(self.names)

    def sample_geometry(self, i: int) -> dict[str, Any]:
        """Item ``i`` without images and targets."""
        return {
            "intrinsics": self.intrinsics.clone(),
            "ego_T_cam": self.ego_T_cam.clone(),
            "ego_pose": torch.eye(4, dtype=torch.float64),  # Cam2BEV has no global pose
            "meta": {
                "sample_token": f"{self.split}/{self.names[i]}",
                "map_id": "",
                "camera_names": list(self.rig.camera_names),
                "dataset": "cam2bev",
                "split": self.split,
            },
        }

    def targets(self, i: int) -> dict[str, torch.Tensor]:
        """``bev_gt (C, Y, X)`` one-hot, ``bev_valid``, ``camplane_gt (N, C, Xc, Zc)``, ``camplane_valid``."""
        path = self.label_folder / self.names[i]
        rgb = read_rgb(path, "Cam2BEV image")
        if rgb.shape[:2] != self.geom.image_size_hw:
            raise DatasetError(
                f"Cam2BEV label {path} is {rgb.shape[1]} x {rgb.shape[0]}, the rig's "
                f"bev_ground_truth says {self.geom.image_size_hw[1]} x {self.geom.image_size_hw[0]}"
            )
        ids = decode_label(rgb, str(path))
        c = self.classes.num_classes
        grid_ids, _ = label_to_grid(ids, self.grid, self.geom)
        valid = (grid_ids >= 0) & (grid_ids < c) & (grid_ids != (-2 if self.ignore is None else self.ignore))
        onehot = np.zeros((c, *self.grid.shape), np.uint8)
        rows, cols = np.nonzero(valid)
        onehot[grid_ids[rows, cols], rows, cols] = 1
        plane, plane_valid = label_camplane(
            ids,
            self.ego_T_cam.double().numpy(),
            self.plane,
            self.geom,
            c,
            self.ignore,
            self.cfg.gt.camplane_supersample,
        )
        return {
            "bev_gt": torch.from_numpy(onehot),
            "bev_valid": torch.from_numpy(valid),
            "camplane_gt": torch.from_numpy(plane),
            "camplane_valid": torch.from_numpy(plane_valid),
        }

    def __getitem__(self, i: int) -> dict[str, Any]:
        if not 0 <= i < len(self):
            raise IndexError(f"Cam2BEV {self.split}: index {i} out of range 0..{len(self) - 1}")
        sample = self.sample_geometry(i)
        h, w = self.cfg.data.image_size_hw
        images = []
        for folder in self.folders.values():
            path = folder / self.names[i]
            rgb = read_rgb(path, "Cam2BEV image")
            if rgb.shape[:2] != self.rig.image_size_hw:
                raise DatasetError(
                    f"Cam2BEV image {path} is {rgb.shape[1]} x {rgb.shape[0]}, the rig "
                    f"'{self.rig.name}' expects {self.rig.image_size_hw[1]} x {self.rig.image_size_hw[0]}"
                )
            if (h, w) != rgb.shape[:2]:
                rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
            images.append(rgb.transpose(2, 0, 1))
        sample["images"] = torch.from_numpy(np.ascontiguousarray(np.stack(images)))
        sample.update(self.targets(i))
        return sample
