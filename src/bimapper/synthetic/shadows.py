"""Cast shadows of the synthetic world's boxes: a shadow map seen from the sun.

The map is an orthographic view along the sun direction ``s``: a world point ``P`` lands at
``(P . e1, P . e2)`` (``e1`` horizontal, ``e2 = s x e1``; texels of ``res`` metres on the ground in
both directions, so ``e2``'s texels are ``res sin(elevation)``). Every box face that faces the sun
is filled with its id, the faces farthest from the sun first, so each texel holds the face nearest
the sun along that line. ``P`` is in shadow when that face's plane lies in front of it towards the
sun (more than 2 cm along ``s``). This covers shadows on the ground and on other boxes alike.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

__all__ = ["ShadowMap"]

_FACES = np.array([[0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7], [4, 5, 6, 7]])
_BIAS = 0.02


class ShadowMap:
    """Which world points the boxes ``corners (B, 8, 3)`` shade from the sun ``sun (3,)`` (unit, towards
    the sun), for points within ``radius`` m of ``centre (2,)`` and heights ``z_range``."""

    def __init__(self, corners: np.ndarray, sun, centre, radius: float = 80.0, z_range=(-5.0, 25.0), res=0.1) -> None:
        s = np.asarray(sun, np.float64)
        self.s = s / np.linalg.norm(s)
        up = np.array([0.0, 0.0, 1.0])
        e1 = np.cross(up, self.s)
        e1 = e1 / np.linalg.norm(e1) if np.linalg.norm(e1) > 1e-6 else np.array([1.0, 0.0, 0.0])
        self.e1, self.e2 = e1, np.cross(self.s, e1)
        sin_el = max(math.sqrt(max(1 - np.dot(self.e2, up) ** 2, 0.0)), 0.05)  # |horizontal part of e2|
        self.res = np.array([res, res * sin_el])
        cx, cy = centre
        box = np.array([[cx + dx, cy + dy, z] for dx in (-radius, radius) for dy in (-radius, radius) for z in z_range])
        ab = self._project(box)
        self.origin = ab.min(axis=0)
        size = np.ceil((ab.max(axis=0) - self.origin) / self.res).astype(int) + 1
        self.ids = np.zeros((int(size[1]), int(size[0])), np.int32)
        faces = corners[:, _FACES]  # (B, 5, 4, 3)
        normals = np.cross(faces[:, :, 1] - faces[:, :, 0], faces[:, :, 3] - faces[:, :, 0])
        normals /= np.linalg.norm(normals, axis=-1, keepdims=True) + 1e-12
        toward = normals @ self.s > 1e-6
        bi, fi = np.nonzero(toward)
        polys = faces[bi, fi]  # (F, 4, 3)
        order = np.argsort(polys.mean(axis=1) @ self.s, kind="stable")  # farthest from the sun first
        polys, self.n = polys[order], normals[bi, fi][order]
        self.d = np.einsum("fc,fc->f", self.n, polys[:, 0])
        self.n_s = self.n @ self.s  # per face: how fast a point moves off it towards the sun
        pix = np.round((self._project(polys.reshape(-1, 3)) - self.origin) / self.res * 16).astype(np.int64)
        pix = np.clip(pix, -(2**20), 2**20).astype(np.int32).reshape(-1, 4, 2)
        for j, p in enumerate(pix):
            cv2.fillConvexPoly(self.ids, p, j + 1, lineType=cv2.LINE_8, shift=4)

    def _project(self, p: np.ndarray) -> np.ndarray:
        return np.stack([p @ self.e1, p @ self.e2], axis=-1)

    def lit(self, points: np.ndarray) -> np.ndarray:
        """``(M,)`` float32: 1 where ``points (M, 3)`` see the sun, 0 in a cast shadow."""
        out = np.ones(len(points), np.float32)
        if len(points) == 0 or len(self.n) == 0:
            return out
        uv = np.floor((self._project(points) - self.origin) / self.res + 0.5).astype(np.int64)
        rows, cols = self.ids.shape
        inside = (uv[:, 0] >= 0) & (uv[:, 0] < cols) & (uv[:, 1] >= 0) & (uv[:, 1] < rows)
        k = np.flatnonzero(inside)
        face = self.ids[uv[k, 1], uv[k, 0]] - 1
        k, face = k[face >= 0], face[face >= 0]
        n = self.n[face]
        ahead = (self.d[face] - np.einsum("mc,mc->m", n, points[k])) / self.n_s[face]
        out[k[ahead > _BIAS]] = 0.0
        return out
