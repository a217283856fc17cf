"""``bimapper predict``: a BEV map (PNG + NPY) from a user's own images and calibration JSON."""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import torch

from bimapper.cli.app import command
from bimapper.errors import BimapperError, ConfigError


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", required=True)
    parser.add_argument("--images", nargs="+", required=True, help="one image per camera, in the rig's camera order")
    parser.add_argument("--calib", required=True, help="calibration JSON in the rig schema (docs/rigs.md)")
    parser.add_argument("--out", required=True, help="output folder")


def _check_rig(calib, trained: dict) -> None:
    names, trained_names = list(calib.camera_names), [c["name"] for c in trained["cameras"]]
    if names != trained_names:
        raise ConfigError(
            f"--calib: cameras {names} do not match the checkpoint's rig {trained_names} (count, names and order "
            "must match: the GV stream has one MLP per camera)"
        )


@command("predict", "Predict a BEV map from your own images and calibration", _arguments)
def run(args: argparse.Namespace) -> int:
    from bimapper.data.classes import get_class_set
    from bimapper.engine.module import CHECKPOINT_KEY, BiMapperTask
    from bimapper.rigs import load_rig
    from bimapper.viz.gt import colour_index

    task = BiMapperTask.from_checkpoint(args.checkpoint)
    cfg = task.cfg
    trained = torch.load(args.checkpoint, map_location="cpu", weights_only=True)[CHECKPOINT_KEY]["rig"]
    calib = load_rig(args.calib)
    _check_rig(calib, trained)
    if len(args.images) != len(calib):
        raise ConfigError(
            f"--images: {len(args.images)} files for {len(calib)} cameras ({', '.join(calib.camera_names)})"
        )
    h, w = calib.image_size_hw
    images = []
    for path in args.images:
        img = cv2.imread(path, cv2.IMREAD_COLOR)
        if img is None:
            raise BimapperError(f"--images: cannot read image '{path}' (missing or not an image)")
        if img.shape[:2] != (h, w):
            raise ConfigError(f"--images: '{path}' is {img.shape[1]} x {img.shape[0]}, the calibration says {w} x {h}")
        img = cv2.resize(img, cfg.data.image_size_hw[::-1], interpolation=cv2.INTER_AREA)
        images.append(cv2.cvtColor(img, cv2.COLOR_BGR2RGB).transpose(2, 0, 1))
    rig = calib.resized(cfg.data.image_size_hw)
    batch = {
        "images": torch.from_numpy(np.stack(images))[None],
        "intrinsics": rig.intrinsics()[None],
        "ego_T_cam": rig.ego_T_cam()[None],
        "ego_pose": torch.eye(4, dtype=torch.float64)[None],
    }
    task.model.eval()
    with torch.no_grad():
        probs = task.model(batch)["bev_logits"][0].softmax(0).numpy()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    np.save(out / "bev_probs.npy", probs.astype(np.float16))
    index = probs.argmax(0).astype(np.uint8)
    np.save(out / "bev_index.npy", index)
    rgb = colour_index(index, get_class_set(cfg.data.classes))[::-1]  # rows flipped: ego left up
    cv2.imwrite(str(out / "bev.png"), cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR))
    print(
        f"wrote {out / 'bev.png'}, bev_index.npy (Y x X classes {list(get_class_set(cfg.data.classes).names)}), "
        f"bev_probs.npy"
    )
    return 0
