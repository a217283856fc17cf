"""Camera-plane ground truth for the Across-Space Loss (SPEC section 3).

For each camera, every cell of its plane ``y_c = h`` is mapped to ego (x, y) with the sample's
``ego_T_cam`` (``geometry.camplane_cells_to_ego``; the y_c value only moves z, which is dropped) and
the map vectors are rasterised there - from the map over a box that covers every plane's footprint,
not from the cropped ego raster, so side cameras get ground truth beyond the BEV patch too. Lines
keep the BEV raster's width in metres and its overlap priority. Soft targets: the planes are
sampled ``supersample`` x ``supersample`` times per cell and averaged (per-cell class coverage, the
classes of a cell sum to 1). Cells whose centre lies outside the map's extent are invalid.

``reference_camplane_gt`` reproduces the released code instead (a documented bug): bilinear
sampling of the ego BEV raster at ``R (p + t)``, zero outside the raster.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import torch
import torch.nn.functional as F

from bimapper.geometry import BEVGrid, CameraPlaneGrid, camplane_to_ego
from bimapper.gt.raster import rasterise
from bimapper.gt.vectors import MapVectorizer

__all__ = ["camplane_gt", "reference_camplane_gt", "FINE_RES_M", "QUERY_MARGIN_M"]

FINE_RES_M = 0.075  # metres per pixel of the ego-frame raster the planes are sampled from (0.15 / 2)
QUERY_MARGIN_M = 2.0


def _fine_thickness(painted_m: float) -> int:
    """OpenCV thickness whose painted width (thickness + 2 px) is ``painted_m`` at FINE_RES_M."""
    return max(int(round(painted_m / FINE_RES_M)) - 2, 1)


def camplane_gt(
    vectorizer: MapVectorizer,
    global_T_ego: np.ndarray,
    ego_T_cam: np.ndarray,
    plane: CameraPlaneGrid,
    bev: BEVGrid,
    thickness: int = 5,
    supersample: int = 4,
    num_classes: int = 4,
) -> tuple[np.ndarray, np.ndarray]:
    """Soft camera-plane targets ``(N, K, Xc, Zc)`` float32 and validity ``(N, Xc, Zc)`` bool.

    Args:
        ego_T_cam: ``(N, 4, 4)`` the sample's extrinsics.
        plane: the ASL grid (its shape is the output shape).
        bev: the BEV grid whose line width (``thickness`` px at its resolution) the planes keep.
    """
    fine = plane.with_shape((plane.shape[0] * supersample, plane.shape[1] * supersample))
    e = torch.as_tensor(ego_T_cam, dtype=torch.float64)
    # plane -> ego is affine per camera: xy = o + x_c ex + z_c ez, from the one mapping function
    basis = camplane_to_ego(torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], dtype=torch.float64), fine.height, e)
    o, ex, ez = (basis[:, 0]).numpy(), (basis[:, 1] - basis[:, 0]).numpy(), (basis[:, 2] - basis[:, 0]).numpy()
    rx, rz = fine.res
    xs = fine.xbound[0] + (np.arange(fine.shape[0]) + 0.5) * rx  # (Xf,) cell-centre x_c
    zs = fine.zbound[0] + (np.arange(fine.shape[1]) + 0.5) * rz  # (Zf,) cell-centre z_c

    def ego(k: int) -> np.ndarray:  # (N, Xf, Zf) ego coordinate k (0 = x, 1 = y) of every fine sample
        a = (o[:, k, None] + ex[:, k, None] * xs[None, :]).astype(np.float32)  # (N, Xf)
        b = (ez[:, k, None] * zs[None, :]).astype(np.float32)  # (N, Zf)
        return a[:, :, None] + b[:, None, :]

    gx, gy = ego(0), ego(1)
    corners = np.stack([g[:, [0, -1]][:, :, [0, -1]].ravel() for g in (gx, gy)], -1)  # footprints: parallelograms
    lo = np.floor((corners.min(0) - QUERY_MARGIN_M) / FINE_RES_M) * FINE_RES_M
    hi = np.ceil((corners.max(0) + QUERY_MARGIN_M) / FINE_RES_M) * FINE_RES_M
    grid = BEVGrid((lo[0], hi[0], FINE_RES_M), (lo[1], hi[1], FINE_RES_M))
    vectors = vectorizer.vectors(global_T_ego, grid.extent)
    res = bev.res[0]
    index, _ = rasterise(
        vectors,
        grid,
        _fine_thickness((thickness + 2) * res),
        num_classes,
        band=_fine_thickness((thickness + 6) * res),
        instances=False,
    )
    inv = np.float32(1.0 / FINE_RES_M)
    cols = ((gx - np.float32(grid.xbound[0])) * inv).astype(np.int32)  # >= 0 by construction: floor == trunc
    rows = ((gy - np.float32(grid.ybound[0])) * inv).astype(np.int32)
    np.clip(cols, 0, grid.nx - 1, out=cols)
    np.clip(rows, 0, grid.ny - 1, out=rows)
    labels = index.ravel()[rows.ravel() * grid.nx + cols.ravel()].reshape(gx.shape)  # (N, Xf, Zf)
    n, xc, zc = labels.shape[0], plane.shape[0], plane.shape[1]
    cover = _coverage(labels, (n, xc, zc), supersample, num_classes)
    xmin, ymin, xmax, ymax = vectorizer.source.bounds
    centre = supersample // 2  # the fine sample at (or next to) each cell's centre decides its validity
    cxy = np.stack(
        [gx[:, centre::supersample, centre::supersample], gy[:, centre::supersample, centre::supersample]], -1
    )
    gpts = _to_global(cxy, global_T_ego)
    valid = (gpts[..., 0] >= xmin) & (gpts[..., 0] <= xmax) & (gpts[..., 1] >= ymin) & (gpts[..., 1] <= ymax)
    return cover, valid


@functools.lru_cache(maxsize=8)
def _cell_offsets(n: int, xc: int, zc: int, s: int, k: int) -> np.ndarray:
    """``cell index * k`` for every fine sample, in the fine samples' (N, Xc*s, Zc*s) order."""
    cells = np.arange(n * xc * zc, dtype=np.int64).reshape(n, xc, 1, zc, 1) * k
    return np.ascontiguousarray(np.broadcast_to(cells, (n, xc, s, zc, s))).ravel()


def _coverage(labels: np.ndarray, shape: tuple[int, int, int], s: int, k: int) -> np.ndarray:
    """Fraction of each class among the s x s labels of every cell: ``(N, K, Xc, Zc)`` float32."""
    n, xc, zc = shape
    flat = _cell_offsets(n, xc, zc, s, k) + labels.ravel()
    counts = np.bincount(flat, minlength=n * xc * zc * k).reshape(n, xc, zc, k)
    return (counts.transpose(0, 3, 1, 2) / float(s * s)).astype(np.float32)


def _to_global(xy: np.ndarray, global_T_ego: np.ndarray) -> np.ndarray:
    """Yaw-only ego (x, y) -> global (x, y)."""
    yaw = math.atan2(global_T_ego[1, 0], global_T_ego[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    x, y = xy[..., 0], xy[..., 1]
    return np.stack([c * x - s * y + global_T_ego[0, 3], s * x + c * y + global_T_ego[1, 3]], -1)


def reference_camplane_gt(
    bev_onehot: np.ndarray, ego_T_cam: np.ndarray, plane: CameraPlaneGrid, bev: BEVGrid
) -> tuple[np.ndarray, np.ndarray]:
    """The released code's camera-plane GT (a known bug, for comparison only).

    Bilinear sampling of the ego one-hot raster ``(K, Y, X)`` at ``(R (p + t))_xy`` for each plane
    cell point ``p = (x_c, h, z_c)``, zero outside the raster; every cell is marked valid.
    """
    e = torch.as_tensor(ego_T_cam, dtype=torch.float64)
    pts = plane.cell_points(torch.float64).reshape(-1, 3)
    wrong = (pts.unsqueeze(0) + e[:, None, :3, 3]) @ e[:, :3, :3].transpose(-1, -2)  # R (p + t)
    g = bev.metres_to_grid_sample(wrong[..., :2]).reshape(len(e), *plane.shape, 2).float()
    src = torch.as_tensor(bev_onehot, dtype=torch.float32).unsqueeze(0).expand(len(e), -1, -1, -1)
    out = F.grid_sample(src, g, mode="bilinear", padding_mode="zeros", align_corners=False)
    return out.numpy(), np.ones((len(e), *plane.shape), bool)
