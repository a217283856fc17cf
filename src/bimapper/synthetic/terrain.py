"""The ground of the realistic synthetic world: a smooth height field z = h(x, y) per town, and rays
intersected with it exactly.

A :class:`Terrain` is a regular grid of heights (global frame, metres) read bilinearly; that bilinear
surface *is* the ground (the map stays 2-D, as HDMapNet's ground truth is: markings are painted at
their (x, y) on it). :func:`town_terrain` builds one per town: three long plane waves (wavelengths
120-320 m) scaled so that the steepest grade is a drawn fraction of ``max_grade`` (crests and sags
where they meet), plus a crown on every road (``crossfall`` falling from the centreline to each
edge, the largest crown where roads meet, smoothed over about 2 m so junctions blend).

:meth:`Terrain.intersect` finds the first hit of each ray: safe steps that cannot pass it (the ray is
at most ``slope_bound`` times its horizontal travel closer per metre), then a safeguarded Newton /
regula-falsi bracket until the ray is within 0.1 mm of the surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["Terrain", "town_terrain", "terrain_pose"]

_TOL = 1e-4  # metres between the ray and the surface at a hit


@dataclass(frozen=True)
class Terrain:
    """Heights ``h (H, W)`` at ``(x0 + j res, y0 + i res)``; beyond the grid the border height continues."""

    x0: float
    y0: float
    res: float
    h: np.ndarray

    def __post_init__(self) -> None:
        h = self.h.astype(np.float32)
        # one row per cell: its corner h00, the x differences of its bottom and top edges and h10 (k = i W + j),
        # so a look-up is one gather; the last row / column repeat (never read: indices stop at W - 2, H - 2)
        gp = np.pad(h.astype(np.float64), ((0, 1), (0, 1)), mode="edge")
        cells = np.stack([gp[:-1, :-1], gp[:-1, 1:] - gp[:-1, :-1], gp[1:, :-1], gp[1:, 1:] - gp[1:, :-1]], -1)
        object.__setattr__(self, "_cells", np.ascontiguousarray(cells.reshape(-1, 4)))
        # the steepest bilinear-patch slope: every edge difference, times sqrt(2) for the diagonal
        ex = np.abs(np.diff(h, axis=1)).max(initial=0.0) / self.res
        ey = np.abs(np.diff(h, axis=0)).max(initial=0.0) / self.res
        object.__setattr__(self, "slope_bound", float(math.hypot(ex, ey)) * 1.05 + 1e-4)

    @classmethod
    def from_function(cls, f, bounds: tuple[float, float, float, float], res: float) -> Terrain:
        """A terrain sampling ``f(x, y)`` (vectorised) on ``bounds = (xmin, xmax, ymin, ymax)`` every ``res`` m."""
        xs = np.arange(bounds[0], bounds[1] + res / 2, res)
        ys = np.arange(bounds[2], bounds[3] + res / 2, res)
        gx, gy = np.meshgrid(xs, ys)
        return cls(float(xs[0]), float(ys[0]), res, np.asarray(f(gx, gy), np.float32))

    def sample(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Height and its exact x / y derivatives (the shape of ``x``) at world points: the bilinear patch
        of the grid cell each point falls in, in float64 (cv2.remap would quantise positions to 1/32 of
        a cell: a staircase), so Newton's method converges quadratically on it."""
        shape = np.shape(x)
        h, hx, hy = self._sample(np.asarray(x, np.float64).ravel(), np.asarray(y, np.float64).ravel())
        return h.reshape(shape), hx.reshape(shape), hy.reshape(shape)

    def _sample(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rows, cols = self.h.shape
        # np.minimum / np.maximum: np.clip's dispatch costs more than the arithmetic at these sizes
        mx = np.minimum(np.maximum((x - self.x0) / self.res, 0), cols - 1)
        my = np.minimum(np.maximum((y - self.y0) / self.res, 0), rows - 1)
        j = np.minimum(mx.astype(np.int64), cols - 2)
        i = np.minimum(my.astype(np.int64), rows - 2)
        fx, fy = mx - j, my - i
        h00, dx0, h10, dx1 = self._cells.take(i * cols + j, axis=0).T
        top, bottom = h00 + dx0 * fx, h10 + dx1 * fx
        h = top + (bottom - top) * fy
        return h, (dx0 * (1 - fy) + dx1 * fy) / self.res, (bottom - top) / self.res

    def height(self, x, y) -> np.ndarray:
        return self.sample(np.atleast_1d(x), np.atleast_1d(y))[0]

    def normals(self, hx: np.ndarray, hy: np.ndarray) -> np.ndarray:
        """Unit upward normals ``(M, 3)`` from slopes."""
        n = np.stack([-hx, -hy, np.ones_like(hx)], -1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def intersect(self, origin: np.ndarray, d: np.ndarray, t_max: float = 300.0) -> tuple[np.ndarray, np.ndarray]:
        """First hit of rays ``origin + t d`` (``d (M, 3)``, any length) with the surface.

        Returns ``t (M,)`` (float64, in units of ``d``) and ``hit (M,)``; rays that rise faster than
        any slope, or meet nothing within ``t_max`` units, are misses. The origin must be above ground.
        """
        o = np.asarray(origin, np.float64)
        d = np.asarray(d, np.float64)
        m = len(d)
        t_out, hit = np.full(m, np.inf), np.zeros(m, bool)
        rate_bound = self.slope_bound * np.hypot(d[:, 0], d[:, 1]) - d[:, 2]  # the fastest a ray closes in
        idx = np.flatnonzero(rate_bound > 1e-9)
        h0, hx0, hy0 = (float(v[0]) for v in self.sample(o[:1], o[1:2]))
        f0 = float(o[2] - h0)
        if f0 <= 0 or idx.size == 0:
            return t_out, hit
        # the state of the rays still searching, kept compact (the arrays shrink as rays finish)
        ids, lb = idx, rate_bound[idx]
        dx, dy, dz = (np.ascontiguousarray(d[idx, c]) for c in range(3))
        dxy = np.hypot(dx, dy)
        dxy_safe = np.maximum(dxy, 1e-9)
        n = idx.size
        # safeguarded Newton on f(t) = ray z - h: from the current point t (f, slope fp = df/dt), kept
        # inside the bracket [lo, hi] (f(lo) >= 0 > f(hi)): where Newton leaves it, regula falsi with
        # the Illinois halving of the end that stays; before a bracket exists, never shorter than the
        # safe step from lo (no hit can come before it)
        t = np.zeros(n)
        f = np.full(n, f0)
        fp = dz - hx0 * dx - hy0 * dy
        lo, flo = np.zeros(n), np.full(n, f0)
        hi, fhi = np.full(n, np.inf), np.zeros(n)
        side = np.zeros(n, np.int8)  # which end moved last: +1 lo, -1 hi (for the Illinois halving)
        for _ in range(24):
            if ids.size == 0:
                break
            step = np.where(fp < -1e-12, t - f / np.minimum(fp, -1e-12), np.inf)  # Newton
            bracketed = np.isfinite(hi)
            if not bracketed.all():
                # unbracketed: Newton, never shorter than the safe step, never more than 20 m + 50 % farther
                # horizontally (a tight bracket when Newton overshoots a far, grazing hit)
                safe = lo + flo / lb
                reach = lo + (20.0 + 0.5 * lo * dxy) / dxy_safe
                step = np.where(bracketed, step, np.maximum(np.minimum(step, reach), safe))
            outside = bracketed & ~((step > lo) & (step < hi))
            if outside.any():
                k = np.flatnonzero(outside)
                span = hi[k] - lo[k]
                step[k] = lo[k] + span * flo[k] / (flo[k] - fhi[k])
            step = np.minimum(step, t_max * 1.01)
            h, hx, hy = self._sample(o[0] + step * dx, o[1] + step * dy)
            new_f = o[2] + step * dz - h
            t, f = step, new_f
            fp = dz - hx * dx - hy * dy
            above = new_f >= 0
            # Illinois: the end that did not move twice running has its value halved (falsi stays superlinear)
            flo, fhi = (
                np.where(above, new_f, np.where(side == -1, 0.5 * flo, flo)),
                np.where(above, np.where(side == 1, 0.5 * fhi, fhi), new_f),
            )
            lo, hi = np.where(above, step, lo), np.where(above, hi, step)
            side = np.where(above, 1, -1).astype(np.int8)
            done = np.abs(new_f) < _TOL
            t_out[ids[done]] = step[done]
            hit[ids[done]] = True
            keep = ~(done | ((step >= t_max) & above))
            if not keep.all():
                ids, lb, dx, dy, dz, dxy, dxy_safe = (v[keep] for v in (ids, lb, dx, dy, dz, dxy, dxy_safe))
                t, f, fp, lo, flo, hi, fhi, side = (v[keep] for v in (t, f, fp, lo, flo, hi, fhi, side))
        if ids.size:  # bracketed but not yet within the tolerance: the regula-falsi point of the bracket
            k = np.isfinite(hi)
            t_out[ids[k]] = lo[k] + (hi[k] - lo[k]) * flo[k] / (flo[k] - fhi[k])
            hit[ids[k]] = True
        return t_out, hit


def _plane_waves(rng: np.random.Generator, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    h = np.zeros_like(gx)
    for _ in range(3):
        wavelength, heading, phase = rng.uniform(120, 320), rng.uniform(0, 2 * math.pi), rng.uniform(0, 2 * math.pi)
        k = 2 * math.pi / wavelength
        h += rng.uniform(0.5, 1.0) * np.sin(k * (math.cos(heading) * gx + math.sin(heading) * gy) + phase) / k
    return h


def town_terrain(
    town, rng: np.random.Generator, max_grade: float, crossfall: float, res: float = 1.0, margin: float = 320.0
) -> Terrain:
    """The terrain of ``town`` (see the module docstring); ``rng`` is the town's own stream."""
    xmin, ymin, xmax, ymax = town.road_area.bounds
    x0, y0 = math.floor((xmin - margin) / res) * res, math.floor((ymin - margin) / res) * res
    w = int(math.ceil((xmax + margin - x0) / res)) + 1
    hgt = int(math.ceil((ymax + margin - y0) / res)) + 1
    gx, gy = np.meshgrid(x0 + res * np.arange(w), y0 + res * np.arange(hgt))
    base = _plane_waves(rng, gx, gy)
    sy, sx = np.gradient(base, res)
    steepest = float(np.hypot(sx, sy).max())
    base *= rng.uniform(0.6, 1.0) * max_grade / max(steepest, 1e-9)
    crown = np.full(gx.shape, -np.inf, np.float32)
    for road in town.roads:
        canvas = np.full(gx.shape, 255, np.uint8)
        pts = ((np.asarray(road.centre.coords) - (x0, y0)) / res * 16).round().astype(np.int32)
        cv2.polylines(canvas, [pts], False, 0, 1, cv2.LINE_8, shift=4)
        dist = cv2.distanceTransform(canvas, cv2.DIST_L2, 5) * res
        np.maximum(crown, -crossfall * np.minimum(dist, road.half_width), out=crown)
    crown = cv2.GaussianBlur(crown, (0, 0), 2.0 / res)
    return Terrain(x0, y0, res, (base + crown).astype(np.float32))


def terrain_pose(terrain: Terrain, x: float, y: float, yaw: float) -> tuple[float, float, float, float]:
    """(z, yaw, pitch, roll) of a body at ``(x, y)`` heading ``yaw`` resting on the terrain: its x axis
    in the surface above the heading (so the yaw seen from above is unchanged), its z axis the surface normal (angles of
    ``rotation_from_euler``: Rz(yaw) Ry(pitch) Rx(roll); uphill is a negative pitch)."""
    h, hx, hy = (float(v[0]) for v in terrain.sample(np.array([x]), np.array([y])))
    n = np.array([-hx, -hy, 1.0]) / math.sqrt(hx * hx + hy * hy + 1)
    # the x axis climbs with the surface straight along the heading (seen from above it stays the heading)
    ax = np.array([math.cos(yaw), math.sin(yaw), hx * math.cos(yaw) + hy * math.sin(yaw)])
    ax /= np.linalg.norm(ax)
    ay = np.cross(n, ax)
    return h, math.atan2(ax[1], ax[0]), -math.asin(float(np.clip(ax[2], -1, 1))), math.atan2(ay[2], n[2])
