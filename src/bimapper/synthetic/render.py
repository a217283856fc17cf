"""The multi-camera renderer of the synthetic world: exact pinhole projection at any image size.

Per camera and (supersampled) pixel centre, the ray ``global_T_cam @ K^-1 (u, v, 1)``:

* **ground**: intersected with z = 0 and coloured from a ground texture. The texture is a
  *clipmap* around the ego, rasterised from the town's vectors at three resolutions (near, mid,
  far; each coarser level is rasterised with anti-aliased edges), and each ray samples the level
  that matches its ground footprint, so distant markings blur instead of aliasing. Texel grids are
  snapped to world multiples of their resolution, so textures do not swim between frames.
* **objects**: upright boxes (vehicles, buildings, poles, trees) are drawn face by face into a
  face-id buffer, far to near (back faces culled, faces clipped at the near plane), then every
  covered pixel gets the exact depth of its face's plane and Lambert shading.
* **sky** elsewhere, a gradient by elevation.

Supersampling by ``ss`` in each direction, then area-downsampling, anti-aliases edges. Per-scene
lighting (sun, exposure, tint) and per-image noise come from the caller's seeds. Optional outputs:
a semantic image in the Cam2BEV palette and a depth map (camera z, metres, 0 for sky).
All work is vectorised numpy / OpenCV; no per-pixel Python loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import shapely
from shapely.geometry import Polygon, box

from bimapper.rigs import Rig
from bimapper.synthetic.town import Box3D, Town

__all__ = ["RenderConfig", "Lighting", "Renderer", "SEMANTIC_PALETTE", "polygon_contours"]

# Cam2BEV / Cityscapes colours of the classes the synthetic world renders (RGB).
SEMANTIC_PALETTE = {
    "road": (128, 64, 128),
    "sidewalk": (244, 35, 232),
    "terrain": (152, 251, 152),
    "building": (70, 70, 70),
    "pole": (153, 153, 153),
    "vegetation": (107, 142, 35),
    "sky": (70, 130, 180),
    "car": (0, 0, 142),
    "truck": (0, 0, 70),
}
_SEM_NAMES = list(SEMANTIC_PALETTE)
_SEM_RGB = np.array(list(SEMANTIC_PALETTE.values()), np.uint8)
_SEM = {n: i for i, n in enumerate(_SEM_NAMES)}
_KIND_SEM = {
    "vehicle": _SEM["car"],
    "truck": _SEM["truck"],
    "building": _SEM["building"],
    "pole": _SEM["pole"],
    "tree_trunk": _SEM["vegetation"],
    "tree_crown": _SEM["vegetation"],
}

# ground texture colours (RGB, before lighting) and their semantic class
_TERRAIN, _WALKWAY, _ROAD, _CURB, _WHITE, _YELLOW = (
    (96, 112, 70),
    (168, 166, 160),
    (72, 72, 76),
    (190, 188, 182),
    (235, 235, 230),
    (225, 185, 40),
)
# faces of a box: indices into its 8 corners (bottom 0-3 counter-clockwise, top 4-7), outward order
_FACES = np.array([[0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7], [4, 5, 6, 7]])
_NEAR = 0.05


@dataclass(frozen=True)
class RenderConfig:
    supersample: int = 1  # rays per pixel along each axis (1: textures anti-aliased by the mip levels only)
    # clipmap levels (texel size m, half extent m): a factor 2 between levels, ~1000 x 1000 texels each
    levels: tuple[tuple[float, float], ...] = (
        (0.03, 15.0),
        (0.06, 30.0),
        (0.12, 60.0),
        (0.25, 110.0),
        (0.5, 180.0),
        (1.0, 260.0),
    )
    noise_std: float = 2.0  # grey levels of per-pixel Gaussian noise
    box_range_m: float = 120.0  # objects farther than this from the ego are not drawn


@dataclass(frozen=True)
class Lighting:
    sun: tuple[float, float, float] = (0.4, 0.3, 0.866)  # unit vector towards the sun (world)
    exposure: float = 1.0
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)
    sky_horizon: tuple[int, int, int] = (200, 215, 230)
    sky_zenith: tuple[int, int, int] = (90, 140, 210)

    @classmethod
    def random(cls, rng: np.random.Generator) -> Lighting:
        az, el = rng.uniform(0, 2 * math.pi), rng.uniform(math.radians(25), math.radians(70))
        sun = (math.cos(az) * math.cos(el), math.sin(az) * math.cos(el), math.sin(el))
        tint = tuple(float(v) for v in 1 + rng.normal(0, 0.04, 3))
        return cls(sun, float(rng.uniform(0.8, 1.15)), tint)  # type: ignore[arg-type]


def polygon_contours(geoms, to_pixel) -> list[np.ndarray]:
    """The rings of (multi)polygons as ``cv2.fillPoly`` contours with 4 fractional bits (``shift=4``).

    ``to_pixel`` maps ``(P, 2)`` coordinates to pixel coordinates (pixel centres at integers).
    Exterior and interior rings are all returned, so OpenCV's even-odd fill honours the holes.
    """
    geoms = [g for g in geoms if g is not None and not g.is_empty]
    if not geoms:
        return []
    parts = shapely.get_parts(np.array(geoms, dtype=object))
    rings = shapely.get_rings(parts[shapely.get_type_id(parts) == 3])  # polygons only
    if rings.size == 0:
        return []
    pix = np.round(to_pixel(shapely.get_coordinates(rings)) * 16).astype(np.int32)
    return np.split(pix, np.cumsum(shapely.get_num_coordinates(rings))[:-1])


class _Clipmap:
    """Ground colour and semantic class textures around a centre, at one resolution."""

    def __init__(self, town: Town, centre: tuple[float, float], res: float, half: float, aa: bool) -> None:
        self.res = res
        n = int(math.ceil(2 * half / res))
        self.x0 = math.floor((centre[0] - half) / res) * res
        self.y0 = math.floor((centre[1] - half) / res) * res
        self.size = n
        region = box(self.x0, self.y0, self.x0 + n * res, self.y0 + n * res)
        colour = np.empty((n, n, 3), np.uint8)
        colour[:] = _TERRAIN
        label = np.full((n, n), _SEM["terrain"], np.uint8)
        line = cv2.LINE_AA if aa else cv2.LINE_8
        if town.walkway_area is not None and not town.walkway_area.is_empty:
            self._fill(colour, label, [town.walkway_area.intersection(region)], _WALKWAY, _SEM["sidewalk"], line)
        road = town.road_area.intersection(region) if town.road_area is not None else Polygon()
        self._fill(colour, label, [road], _ROAD, _SEM["road"], line)
        curb = town.curbs_in(region)
        self._fill(colour, None, curb, _CURB, 0, line)
        white, yellow = town.paint_in(region)
        self._fill(colour, None, yellow, _YELLOW, 0, line)
        self._fill(colour, None, white, _WHITE, 0, line)
        self.colour, self.label = colour, label

    def _fill(self, colour, label, geoms, rgb, cls, line) -> None:
        """Fill polygons (holes honoured: OpenCV fills rings even-odd) into the colour and label images."""
        contours = polygon_contours(geoms, lambda xy: (xy - (self.x0, self.y0)) / self.res - 0.5)
        if not contours:
            return
        cv2.fillPoly(colour, contours, rgb, lineType=line, shift=4)
        if label is not None:
            cv2.fillPoly(label, contours, int(cls), lineType=cv2.LINE_8, shift=4)

    def lookup(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bilinear colour ``(M, 3)`` and nearest class ``(M,)`` at world points."""
        mx = ((x - self.x0) / self.res - 0.5).astype(np.float32)
        my = ((y - self.y0) / self.res - 0.5).astype(np.float32)
        return _remap_points(self.colour, mx, my, cv2.INTER_LINEAR), _remap_points(
            self.label, mx, my, cv2.INTER_NEAREST
        )

    def contains(self, x: np.ndarray, y: np.ndarray, margin: float) -> np.ndarray:
        span = self.size * self.res
        return (
            (x > self.x0 + margin)
            & (x < self.x0 + span - margin)
            & (y > self.y0 + margin)
            & (y < self.y0 + span - margin)
        )


def _remap_points(image: np.ndarray, mx: np.ndarray, my: np.ndarray, interp: int) -> np.ndarray:
    """``cv2.remap`` at scattered points (OpenCV maps must be under 32767 wide: fold into rows)."""
    m, width = mx.size, 4096
    rows = -(-m // width)
    pad = rows * width - m
    fx = np.pad(mx, (0, pad)).reshape(rows, width)
    fy = np.pad(my, (0, pad)).reshape(rows, width)
    out = cv2.remap(image, fx, fy, interp, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(rows * width, *image.shape[2:])[:m]


def _box_corners(boxes: list[Box3D]) -> np.ndarray:
    """``(B, 8, 3)`` world corners: bottom ring counter-clockwise (seen from above), then the top ring."""
    b = np.array([(o.x, o.y, o.yaw, o.length, o.width, o.height, o.z0) for o in boxes], np.float64).reshape(-1, 7)
    x, y, yaw, hl, hw, h, z0 = b[:, 0], b[:, 1], b[:, 2], b[:, 3] / 2, b[:, 4] / 2, b[:, 5], b[:, 6]
    dx = np.array([1, -1, -1, 1])[None] * hl[:, None]
    dy = np.array([1, 1, -1, -1])[None] * hw[:, None]
    # (+,+), (-,+), (-,-), (+,-): counter-clockwise seen from above (x forward, y left)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    px, py = x[:, None] + c * dx - s * dy, y[:, None] + s * dx + c * dy
    bottom = np.stack([px, py, np.repeat(z0[:, None], 4, 1)], -1)
    top = np.stack([px, py, (z0 + h)[:, None].repeat(4, 1)], -1)
    return np.concatenate([bottom, top], axis=1)


def _clip_near(poly: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman clip of a camera-frame polygon ``(V, 3)`` to z >= near."""
    out = []
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        ina, inb = a[2] >= _NEAR, b[2] >= _NEAR
        if ina:
            out.append(a)
        if ina != inb:
            t = (_NEAR - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.array(out).reshape(-1, 3)


# Process-wide cache of ground textures: about 6 MB each, so at most ~75 MB (two per level).
_CLIPMAP_CACHE_SIZE = 12
_CLIPMAPS: dict = {}


class Renderer:
    """Renders a town's frames for any rig and image size (see the module docstring)."""

    def __init__(self, town: Town, cfg: RenderConfig = RenderConfig()) -> None:
        self.town, self.cfg = town, cfg

    def _clipmap(self, level: int, ego_xy: tuple[float, float]) -> _Clipmap:
        """Level ``level`` of the ground texture around the ego. Its centre is snapped to a grid of a
        quarter of its half extent (and the extent enlarged by that), so consecutive frames share it
        and a texture is a pure function of the snapped centre: caching cannot change any output."""
        res, half = self.cfg.levels[level]
        step = half / 4
        centre = (round(ego_xy[0] / step) * step, round(ego_xy[1] / step) * step)
        key = (id(self.town), level, res, half, centre)
        hit = _CLIPMAPS.get(key)
        if hit is None or hit[0] is not self.town:
            while len(_CLIPMAPS) >= _CLIPMAP_CACHE_SIZE:
                _CLIPMAPS.pop(next(iter(_CLIPMAPS)))
            hit = (self.town, _Clipmap(self.town, centre, res, half + step, aa=True))
            _CLIPMAPS[key] = hit
        return hit[1]

    def render(
        self,
        global_T_ego: np.ndarray,
        rig: Rig,
        t: float = 0.0,
        lighting: Lighting = Lighting(),
        noise_seed: int = 0,
        semantic: bool = False,
        depth: bool = False,
    ) -> dict[str, np.ndarray]:
        """Render every camera of ``rig`` (intrinsics for ``rig.image_size_hw``) at pose ``global_T_ego``.

        Returns ``images (N, H, W, 3)`` uint8 RGB and optionally ``semantic (N, H, W, 3)`` uint8 in the
        Cam2BEV palette and ``depth (N, H, W)`` float32 camera z in metres (0 for sky).
        """
        ego_xy = (float(global_T_ego[0, 3]), float(global_T_ego[1, 3]))
        maps = [self._clipmap(i, ego_xy) for i in range(len(self.cfg.levels))]
        boxes = [
            b for b in self.town.boxes_at(t) if math.hypot(b.x - ego_xy[0], b.y - ego_xy[1]) < self.cfg.box_range_m
        ]
        corners = _box_corners(boxes) if boxes else np.zeros((0, 8, 3))
        box_rgb = np.array([b.colour for b in boxes], np.float32).reshape(-1, 3)
        box_sem = np.array([_KIND_SEM[b.kind] for b in boxes], np.uint8)
        out: dict[str, list] = {"images": [], "semantic": [], "depth": []}
        rng = np.random.default_rng(noise_seed)
        for cam in rig.cameras:
            rgb, sem, dep = self._camera(
                global_T_ego @ cam.ego_T_cam,
                cam.intrinsics,
                rig.image_size_hw,
                maps,
                (corners, box_rgb, box_sem),
                lighting,
                semantic,
                depth,
            )
            if self.cfg.noise_std > 0:
                rgb = rgb + self.cfg.noise_std * rng.standard_normal(rgb.shape, dtype=np.float32)
            out["images"].append(np.clip(rgb + 0.5, 0, 255).astype(np.uint8))
            out["semantic"].append(sem)
            out["depth"].append(dep)
        result = {"images": np.stack(out["images"])}
        if semantic:
            result["semantic"] = np.stack(out["semantic"])
        if depth:
            result["depth"] = np.stack(out["depth"])
        return result

    def _camera(self, global_T_cam, k, size_hw, maps, boxes, light, want_sem, want_depth):
        ss = self.cfg.supersample
        h, w = size_hw[0] * ss, size_hw[1] * ss
        # pixel-centre rays of the supersampled image, in source-pixel units
        u = (np.arange(w, dtype=np.float32) + 0.5) / ss - 0.5
        v = (np.arange(h, dtype=np.float32) + 0.5) / ss - 0.5
        kinv = np.linalg.inv(k).astype(np.float32)
        xn = (kinv[0, 0] * u[None, :] + kinv[0, 1] * v[:, None] + kinv[0, 2]).ravel()
        yn = np.repeat(kinv[1, 1] * v + kinv[1, 2], w)
        rot = global_T_cam[:3, :3].astype(np.float32)
        origin = global_T_cam[:3, 3]
        dx = rot[0, 0] * xn + rot[0, 1] * yn + rot[0, 2]
        dy = rot[1, 0] * xn + rot[1, 1] * yn + rot[1, 2]
        dz = rot[2, 0] * xn + rot[2, 1] * yn + rot[2, 2]
        npix = h * w
        depth = np.full(npix, np.inf, np.float32)
        colour = np.empty((npix, 3), np.float32)
        sem = np.full(npix, _SEM["sky"], np.uint8)
        # sky gradient by ray elevation (the ground overwrites most of the lower half)
        elev = np.clip(dz / np.sqrt(dx * dx + dy * dy + dz * dz), 0, 1)[:, None]
        colour[:] = (1 - elev) * np.array(light.sky_horizon, np.float32) + elev * np.array(light.sky_zenith, np.float32)

        # ground, on the compressed set of rays that point down
        gi = np.flatnonzero(dz < -1e-6)
        gdz = dz[gi]
        tg = (-origin[2] / gdz).astype(np.float32)
        depth[gi] = tg
        gx, gy = origin[0] + dx[gi] * tg, origin[1] + dy[gi] * tg
        ray_len = np.sqrt(xn[gi] ** 2 + yn[gi] ** 2 + 1)
        # ground footprint of a pixel: dist / f across the ray, elongated by 1 / sin(grazing angle) along
        # it; the mip level uses their geometric mean (isotropic filtering between blur and aliasing)
        footprint = tg * ray_len / (k[0, 0] * ss) * np.sqrt(ray_len / -gdz)
        ground_rgb = np.empty((gi.size, 3), np.float32)
        ground_rgb[:] = _TERRAIN  # beyond the coarsest level
        ground_sem = np.full(gi.size, _SEM["terrain"], np.uint8)
        todo = np.flatnonzero(maps[-1].contains(gx, gy, 1.0))
        for i, m in enumerate(maps):
            if todo.size == 0:
                break
            pick = m.contains(gx[todo], gy[todo], 1.0)
            if i + 1 < len(maps):
                pick &= footprint[todo] < m.res * 1.2  # the finest level whose texels are not smaller than the pixel
            idx = todo[pick]
            if idx.size:
                ground_rgb[idx], ground_sem[idx] = m.lookup(gx[idx], gy[idx])
            todo = todo[~pick]
        colour[gi] = ground_rgb * (0.55 + 0.45 * max(light.sun[2], 0.0))
        sem[gi] = ground_sem

        # objects: a face-id buffer drawn far to near, then exact depth per pixel from the face plane
        if len(boxes[0]):
            self._draw_boxes(global_T_cam, k, ss, (h, w), boxes, light, xn, yn, depth, colour, sem)

        colour *= light.exposure * np.array(light.tint, np.float32)
        img = colour.reshape(h, w, 3)
        img = cv2.resize(img, (size_hw[1], size_hw[0]), interpolation=cv2.INTER_AREA) if ss > 1 else img
        sem_img = _SEM_RGB[_mode(sem.reshape(h, w), ss, len(_SEM_NAMES))] if want_sem else None
        dep = None
        if want_depth:
            dep = np.where(np.isfinite(depth), depth, 0).reshape(h, w)
            if ss > 1:
                dep = dep.reshape(size_hw[0], ss, size_hw[1], ss).mean(axis=(1, 3))
            dep = dep.astype(np.float32)
        return img, sem_img, dep

    def _draw_boxes(self, global_T_cam, k, ss, hw, boxes, light, xn, yn, depth, colour, sem) -> None:
        h, w = hw
        corners, box_rgb, box_sem = boxes
        cam_T_global = np.linalg.inv(global_T_cam)
        pc = corners @ cam_T_global[:3, :3].T + cam_T_global[:3, 3]  # (B, 8, 3) camera frame
        keep = (pc[..., 2] > _NEAR).any(axis=1)
        kss = k.copy()
        kss[:2] *= ss
        kss[0, 2] = ss * (k[0, 2] + 0.5) - 0.5
        kss[1, 2] = ss * (k[1, 2] + 0.5) - 0.5
        faces = pc[:, _FACES]  # (B, 5, 4, 3)
        normals = np.cross(faces[:, :, 1] - faces[:, :, 0], faces[:, :, 3] - faces[:, :, 0])
        centres = faces.mean(axis=2)
        visible = (np.einsum("bfc,bfc->bf", normals, centres) < 0) & keep[:, None]
        bi, fi = np.nonzero(visible)
        if bi.size == 0:
            return
        order = np.argsort(-np.linalg.norm(centres[bi, fi], axis=1), kind="stable")
        bi, fi = bi[order], fi[order]
        ids = np.zeros((h, w), np.int32)
        plane_n = normals[bi, fi] / np.linalg.norm(normals[bi, fi], axis=1, keepdims=True)
        plane_d = np.einsum("fc,fc->f", plane_n, faces[bi, fi, 0])
        polys = faces[bi, fi]  # (F, 4, 3)
        z = polys[..., 2]
        whole = (z >= _NEAR).all(axis=1)
        zs = np.where(z >= _NEAR, z, 1.0)
        uv = np.stack(
            [
                kss[0, 0] * polys[..., 0] / zs + kss[0, 1] * polys[..., 1] / zs + kss[0, 2],
                kss[1, 1] * polys[..., 1] / zs + kss[1, 2],
            ],
            axis=-1,
        )
        outside = (
            (uv[..., 0] < -1).all(1) | (uv[..., 0] > w).all(1) | (uv[..., 1] < -1).all(1) | (uv[..., 1] > h).all(1)
        )
        pts_all = np.round(np.clip(uv, -(2**15), 2**15) * 16).astype(np.int32)  # OpenCV: integer = pixel centre
        for j in np.flatnonzero(~(whole & outside)):
            if whole[j]:
                pts = pts_all[j]
            else:
                poly = _clip_near(polys[j])
                if len(poly) < 3:
                    continue
                puv = np.stack(
                    [
                        kss[0, 0] * poly[:, 0] / poly[:, 2] + kss[0, 1] * poly[:, 1] / poly[:, 2] + kss[0, 2],
                        kss[1, 1] * poly[:, 1] / poly[:, 2] + kss[1, 2],
                    ],
                    axis=-1,
                )
                pts = np.round(np.clip(puv, -(2**15), 2**15) * 16).astype(np.int32)
            cv2.fillConvexPoly(ids, pts, int(j) + 1, lineType=cv2.LINE_8, shift=4)
        hit = np.flatnonzero(ids.ravel())
        if hit.size == 0:
            return
        face = ids.ravel()[hit] - 1
        n = plane_n[face]
        denom = n[:, 0] * xn[hit] + n[:, 1] * yn[hit] + n[:, 2]
        z = plane_d[face] / np.where(np.abs(denom) > 1e-9, denom, 1e-9)
        front = (z > _NEAR) & (z < depth[hit])
        hit, face, z = hit[front], face[front], z[front]
        depth[hit] = z
        world_n = n[front] @ global_T_cam[:3, :3].T
        lambert = np.clip(world_n @ np.array(light.sun), 0, 1)
        colour[hit] = box_rgb[bi[face]] * (0.45 + 0.55 * lambert)[:, None]
        sem[hit] = box_sem[bi[face]]


def _mode(labels: np.ndarray, ss: int, classes: int) -> np.ndarray:
    """Most frequent label in every ``ss x ss`` block (the semantic image at output size)."""
    if ss == 1:
        return labels
    h, w = labels.shape[0] // ss, labels.shape[1] // ss
    blocks = labels.reshape(h, ss, w, ss).transpose(0, 2, 1, 3).reshape(h, w, ss * ss)
    counts = (blocks[..., None] == np.arange(classes, dtype=labels.dtype)).sum(axis=2)
    return counts.argmax(axis=-1)
