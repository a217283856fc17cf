"""Reading camera images from disk with errors that name the file."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from bimapper.errors import DatasetError

__all__ = ["read_rgb"]


def read_rgb(path: Path, what: str = "image") -> np.ndarray:
    """``(H, W, 3)`` uint8 RGB of ``path``; a missing or unreadable file is a ``DatasetError`` naming it
    (``what`` says which kind of image, e.g. "nuScenes image")."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        problem = "is missing" if not Path(path).is_file() else "is not a readable image (corrupt or truncated?)"
        raise DatasetError(f"{what} {path} {problem}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
