"""Worn road surfaces of the realistic world (``realism.surface``): drawing a town's
:class:`~bimapper.synthetic.world.Wear` into a ground-texture level, and the asphalt grain.

The wear is solid-colour polygon layers (patches, tyre marks, the paint cut into 2.5 m pieces each
faded by a 6 m noise field to as little as a quarter of its contrast, about a fifth of the pieces
gone, later patches over the paint, puddles), so a texture level costs a few ``fillPoly`` calls;
the noise is a function of world position, so every level and every frame agree. Classes are
unchanged: wear is still road. The grain is applied per pixel at render time.
"""

from __future__ import annotations

import cv2
import numpy as np
import shapely

from bimapper.synthetic.world import Wear, value_noise_at

__all__ = ["draw_worn_road", "grain"]

_MANHOLE = (62, 62, 64)


def draw_worn_road(cm, wear: Wear, region, line: int) -> np.ndarray:
    """Wear on clipmap ``cm`` (its ``colour`` already holds terrain, walkway, road and curbs; the
    town's own paint is not drawn: the wear layers carry it, faded): every layer is a solid-colour
    fill, then the manhole covers. Returns the wetness ``(n, n)`` uint8 (the puddles)."""
    # small pieces: fillPoly clips them to the level, no intersection needed
    for rgb, cs in wear.layer_contours_in(region, cm.to_pixel):
        cv2.fillPoly(cm.colour, cs, rgb, lineType=line, shift=4)
    res = cm.res
    if wear.manholes:
        xy = np.array([(p.x, p.y) for p in wear.manholes])
        for x, y in xy[shapely.contains_xy(region, xy[:, 0], xy[:, 1])]:
            centre = (int(round(((x - cm.x0) / res - 0.5) * 16)), int(round(((y - cm.y0) / res - 0.5) * 16)))
            radius = int(round(0.35 / res * 16))
            cv2.circle(cm.colour, centre, radius, _MANHOLE, -1, lineType=line, shift=4)
            cv2.circle(cm.colour, centre, radius, (96, 96, 98), max(1, int(0.04 / res)), lineType=line, shift=4)
    wet = np.zeros((cm.size, cm.size), np.uint8)
    puddles = wear.puddle_contours_in(region, cm.to_pixel)
    if puddles:
        cv2.fillPoly(wet, puddles, 255, lineType=line, shift=4)
    return wet


def grain(x: np.ndarray, y: np.ndarray, footprint: np.ndarray, seed: int) -> np.ndarray:
    """Brightness factor ``(M,)`` of asphalt grain at world points: +-6 % from a 0.5 m noise field,
    faded out where a pixel covers more than a quarter metre (it would alias)."""
    amplitude = 0.12 * np.clip(0.25 / np.maximum(footprint, 1e-6), 0, 1)
    return (1 + amplitude * (value_noise_at(x, y, 0.5, seed) - 0.5)).astype(np.float32)
