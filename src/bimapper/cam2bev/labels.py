"""Cam2BEV BEV-label geometry: label pixels <-> ego metres, labels on a BEV grid and on camera planes.

The label image (``bev_ground_truth`` of the rig file: 604 x 964 px at 0.0732517 m/px) has ego
forward along +column and ego left along -row (row 0 is ego left). The ego origin is the pixel
*corner* (column 482, row 302), so that the label spans x in [-482 r, 482 r] = [-35.31, 35.31] m
and y in [-302 r, 302 r] = [-22.12, 22.12] m, and the Cam2BEV network protocol (crop rows 61..542,
nearest resize with half-pixel centres to 256 x 512) is exactly the grid x in [-35.31, 35.31],
y in [-17.65, 17.65] at 0.137919 m (SPEC section 6). Sampling a label at grid-cell centres
(:func:`label_to_grid`) reproduces that crop + ``INTER_NEAREST_EXACT`` pixel for pixel, and works for
any grid inside the label (the ``cam2bev-reference`` 200 x 400 grid over the full extent too).
Labels are never interpolated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from bimapper.errors import RigError
from bimapper.geometry import BEVGrid, CameraPlaneGrid, camplane_to_ego
from bimapper.rigs import rig_section

__all__ = ["LabelGeometry", "label_to_grid", "label_camplane"]


@dataclass(frozen=True)
class LabelGeometry:
    """Size ``(H, W)`` of the BEV label image, metres per pixel, and the ego origin as a pixel corner ``(u, v)``."""

    image_size_hw: tuple[int, int]
    metres_per_pixel: float
    origin_uv: tuple[float, float]

    @classmethod
    def from_rig(cls, rig: str) -> LabelGeometry:
        source, bev = rig_section(rig, "bev_ground_truth")
        try:
            return cls(
                tuple(int(v) for v in bev["image_size_hw"]),
                float(bev["metres_per_pixel"]),
                tuple(float(v) for v in bev["centre_pixel_uv"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise RigError(
                f"{source}: bev_ground_truth needs image_size_hw, metres_per_pixel, centre_pixel_uv ({exc})"
            ) from None

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` in ego metres covered by the label."""
        (h, w), r, (u0, v0) = self.image_size_hw, self.metres_per_pixel, self.origin_uv
        return (-u0 * r, (w - u0) * r, -(h - v0) * r, v0 * r)

    def pixel_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ego ``(..., 2)`` -> label (column, row) ints and ``inside`` (float64 arithmetic)."""
        xy = np.asarray(xy, np.float64)
        r, (u0, v0) = self.metres_per_pixel, self.origin_uv
        u = np.floor(xy[..., 0] / r + u0).astype(np.int64)
        v = np.floor(v0 - xy[..., 1] / r).astype(np.int64)
        h, w = self.image_size_hw
        inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
        return u, v, inside


def label_to_grid(ids: np.ndarray, grid: BEVGrid, geom: LabelGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Label class ids ``(H, W)`` -> ``(Y, X)`` ids on ``grid`` (row 0 = ymin) and ``(Y, X)`` inside-the-label.

    Cells whose centre falls outside the label get id -1.
    """
    assert ids.shape == geom.image_size_hw, (ids.shape, geom.image_size_hw)
    centres = grid.cell_centres(torch.float64).numpy()  # (Y, X, 2)
    u, v, inside = geom.pixel_of(centres)
    out = np.full(grid.shape, -1, np.int8)
    out[inside] = ids[v[inside], u[inside]]
    return out, inside


def label_camplane(
    ids: np.ndarray,
    ego_T_cam: np.ndarray,
    plane: CameraPlaneGrid,
    geom: LabelGeometry,
    num_classes: int,
    ignore: int | None,
    supersample: int = 4,
) -> tuple[np.ndarray, np.ndarray]:
    """Soft camera-plane targets from the full-extent label.

    Args:
        ids: ``(H, W)`` label class ids.
        ego_T_cam: ``(N, 4, 4)``.
        num_classes: channels of the output; ids >= num_classes or == ``ignore`` are not counted.
        ignore: an id that marks samples as unlabelled (occluded), or None.
    Returns:
        ``(N, C, Xc, Zc)`` float32 class coverage over the labelled samples of each cell, and
        ``(N, Xc, Zc)`` bool valid: the cell centre lies inside the label and is labelled.
    """
    fine = plane.with_shape((plane.shape[0] * supersample, plane.shape[1] * supersample))
    xz = fine.cell_centres(torch.float64).reshape(1, -1, 2)
    xy = camplane_to_ego(xz, plane.height, torch.from_numpy(np.asarray(ego_T_cam, np.float64))).numpy()
    u, v, inside = geom.pixel_of(xy)  # (N, P)
    lab = np.full(u.shape, -1, np.int64)
    lab[inside] = ids[v[inside], u[inside]]
    ok = (lab >= 0) & (lab < num_classes) & (lab != (-2 if ignore is None else ignore))
    n, (xc, zc), s = len(ego_T_cam), plane.shape, supersample
    onehot = np.zeros((n, num_classes, xc * s * zc * s), np.float32)
    cols = np.nonzero(ok)
    onehot[cols[0], lab[cols], cols[1]] = 1.0
    onehot = onehot.reshape(n, num_classes, xc, s, zc, s).sum((3, 5))
    count = ok.reshape(n, xc, s, zc, s).sum((2, 4))
    cover = onehot / np.maximum(count, 1)[:, None]
    centre = ok.reshape(n, xc * s, zc * s)[:, s // 2 :: s, s // 2 :: s]
    return cover.astype(np.float32), centre & (count > 0)
