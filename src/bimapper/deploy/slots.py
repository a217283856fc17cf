"""Camera-slot mapping: which of a vehicle's cameras feeds which camera slot of a trained model.

A model is built for the camera count and order of its training rig (its *slots*). Another vehicle's
cameras are fed to it through an explicit map ``slot -> camera`` (repeats allowed: the paper fed its
4-camera robot by repeating the left and right images into the six nuScenes slots). Each slot then
receives that camera's image **and its calibration**: the LV stream and every geometric view
transform (IPM, LSS, BEVFormer, HDMapNet's extrinsics step) place it correctly in the ego frame; the
GV stream's per-slot MLP was learned for the training camera of that slot and sees another view
(docs/ROBUSTNESS.md).

Map syntax: ``SLOT=CAMERA`` pairs separated by commas, or a JSON file holding ``{"SLOT": "CAMERA"}``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from bimapper.errors import BimapperError, ConfigError
from bimapper.files import check_name, read_limited, short
from bimapper.rigs import Camera, Rig

__all__ = ["SlotMap", "parse_slot_map", "remap_cameras", "remap_sample", "CAMERA_AXIS_KEYS"]

CAMERA_AXIS_KEYS = (
    "images",
    "intrinsics",
    "ego_T_cam",
    "images_ipm",
    "intrinsics_ipm",
    "camplane_gt",
    "camplane_valid",
)
"""Sample keys whose first axis is the camera axis N (docs/conventions.md batch schema)."""


@dataclass(frozen=True)
class SlotMap:
    """``slots[i]`` = the model slot name, ``cameras[i]`` = the vehicle camera feeding it."""

    slots: tuple[str, ...]
    cameras: tuple[str, ...]

    def as_dict(self) -> dict[str, str]:
        return dict(zip(self.slots, self.cameras, strict=True))


def parse_slot_map(text_or_path: str | Mapping[str, str]) -> SlotMap:
    """A slot map from ``"SLOT=CAM,SLOT=CAM"``, a JSON file path, or a mapping."""
    if isinstance(text_or_path, Mapping):
        pairs = list(text_or_path.items())
    elif Path(text_or_path).suffix == ".json" or Path(text_or_path).is_file():
        path = Path(text_or_path)
        try:
            data = json.loads(read_limited(path, "slot map"))
        except (BimapperError, ValueError) as exc:
            raise ConfigError(f"--slots: cannot read {path} as JSON ({short(str(exc), 300)})") from None
        if not isinstance(data, dict) or not all(isinstance(v, str) for v in data.values()):
            raise ConfigError(f'--slots: {path} must hold a JSON object {{"SLOT": "CAMERA", ...}}')
        pairs = list(data.items())
    else:
        pairs = []
        for item in (p.strip() for p in str(text_or_path).split(",") if p.strip()):
            slot, sep, cam = item.partition("=")
            if not sep or not slot.strip() or not cam.strip():
                raise ConfigError(f"--slots: '{item}' is not SLOT=CAMERA (e.g. CAM_FRONT_LEFT=left)")
            pairs.append((slot.strip(), cam.strip()))
    for slot, cam in pairs:
        check_name(slot, "--slots: slot name", ConfigError)
        check_name(cam, f"--slots: camera of slot {slot}", ConfigError)
    slots = [s for s, _ in pairs]
    dup = sorted({s for s in slots if slots.count(s) > 1})
    if dup:
        raise ConfigError(f"--slots: slot(s) {dup} given more than once")
    return SlotMap(tuple(slots), tuple(c for _, c in pairs))


def remap_cameras(rig: Rig, trained: Rig, slots: SlotMap | None) -> tuple[Rig, list[int]]:
    """The rig the model sees and, per model slot, the index of the vehicle camera feeding it.

    Without ``slots`` the vehicle's cameras must be the trained ones (names and order). With it, every
    trained slot must be mapped to an existing camera of ``rig``; the returned rig holds those cameras
    (their own calibration) under the slot names, in slot order.
    """
    names, trained_names = list(rig.camera_names), list(trained.camera_names)
    if slots is None:
        if names != trained_names:
            raise ConfigError(
                f"calibration: cameras {names} do not match the checkpoint's rig {trained_names} (count, names and "
                "order must match: the GV stream has one MLP per camera slot); give a camera-slot map "
                "(--slots SLOT=CAMERA,..., docs/ROBUSTNESS.md) to feed other cameras"
            )
        return rig, list(range(len(rig)))
    mapping = slots.as_dict()
    unknown_slots = sorted(set(mapping) - set(trained_names))
    if unknown_slots:
        raise ConfigError(f"--slots: {unknown_slots} are not slots of the checkpoint's rig {trained_names}")
    missing = [s for s in trained_names if s not in mapping]
    if missing:
        raise ConfigError(f"--slots: slot(s) {missing} have no camera (every slot of {trained_names} needs one)")
    unknown_cams = sorted({c for c in mapping.values() if c not in names})
    if unknown_cams:
        raise ConfigError(f"--slots: camera(s) {unknown_cams} are not in the calibration's cameras {names}")
    index = [names.index(mapping[s]) for s in trained_names]
    cams = tuple(
        Camera(slot, rig.cameras[i].intrinsics, rig.cameras[i].ego_T_cam)
        for slot, i in zip(trained_names, index, strict=True)
    )
    return Rig(f"{rig.name} (slots of {trained.name})", rig.image_size_hw, cams), index


def remap_sample(sample: dict[str, Any], index: Sequence[int], slot_names: Sequence[str]) -> dict[str, Any]:
    """A sample (no batch axis) with its camera axis re-indexed to the model's slots (repeats allowed)."""
    idx = torch.as_tensor(list(index), dtype=torch.long)
    out = {k: (v.index_select(0, idx) if k in CAMERA_AXIS_KEYS else v) for k, v in sample.items()}
    if "meta" in sample:
        out["meta"] = {**sample["meta"], "camera_names": list(slot_names)}
    return out
