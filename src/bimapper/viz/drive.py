"""A drive as a clip (``bimapper viz drive``): per frame of one scene the forward camera, the ground
truth and the prediction on the BEV grid, with the memory of a temporal model carried from frame to
frame, so a person can watch what the map keeps. MP4 through OpenCV's writer, GIF through Pillow
(chosen by the file's extension; a GIF needs no video encoder)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from bimapper.data.classes import ClassSet
from bimapper.errors import ConfigError
from bimapper.viz.gt import colour_index

__all__ = ["drive_frame", "write_clip"]


def _fit(img: np.ndarray, height: int) -> np.ndarray:
    w = max(1, round(img.shape[1] * height / img.shape[0]))
    return cv2.resize(img, (w, height), interpolation=cv2.INTER_NEAREST)


def drive_frame(
    camera: np.ndarray, gt_index: np.ndarray, pred_index: np.ndarray, classes: ClassSet, label: str, height: int = 160
) -> np.ndarray:
    """One clip frame ``(H, W, 3)`` uint8 RGB: the camera image, then the ground-truth and predicted
    BEV (ego left up, forward right; registry colours), side by side, with ``label`` on top."""
    parts = [_fit(camera, height)]
    for index in (gt_index, pred_index):
        parts.append(_fit(colour_index(index, classes)[::-1], height))
        parts.append(np.full((height, 4, 3), 255, np.uint8))
    frame = np.ascontiguousarray(np.concatenate(parts[:-1], axis=1))
    bar = np.full((22, frame.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, label, (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([bar, frame], axis=0)


def write_clip(frames: list[np.ndarray], path: str | Path, fps: float = 2.0) -> Path:
    """Write RGB ``frames`` to ``path`` (``.gif`` or ``.mp4``); returns the path."""
    path = Path(path)
    if not frames:
        raise ConfigError("viz drive: no frames to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
        return path
    if path.suffix.lower() != ".mp4":
        raise ConfigError(f"--out {path}: expected a .gif or .mp4 file")
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    if not writer.isOpened():
        raise ConfigError(f"--out {path}: this OpenCV cannot write MP4 here; write a .gif instead")
    for f in frames:
        writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    writer.release()
    return path
