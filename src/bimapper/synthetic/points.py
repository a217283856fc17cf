"""Sampling images at scattered points (the renderer's textures, the terrain's height grid)."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["remap_points"]


def remap_points(image: np.ndarray, mx: np.ndarray, my: np.ndarray, interp: int) -> np.ndarray:
    """``cv2.remap`` of ``image`` at the pixel coordinates ``(mx, my)`` ``(M,)`` (border replicated):
    ``(M, *channels)``. OpenCV maps must be under 32767 wide, so the points are folded into rows."""
    m, width = mx.size, 4096
    rows = -(-m // width)
    pad = rows * width - m
    fx = np.pad(mx, (0, pad)).reshape(rows, width)
    fy = np.pad(my, (0, pad)).reshape(rows, width)
    out = cv2.remap(image, fx, fy, interp, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(rows * width, *image.shape[2:])[:m]
