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
from shapely.geometry import Polygon, box

from bimapper.rigs import Rig
from bimapper.synthetic.lighting import Lighting, fog, shade, wet_sheen
from bimapper.synthetic.points import remap_points
from bimapper.synthetic.rings import RingSet
from bimapper.synthetic.shadows import ShadowMap
from bimapper.synthetic.surface import draw_worn_road, grain
from bimapper.synthetic.town import Box3D, Town
from bimapper.synthetic.world import World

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
    "person": (255, 0, 0),  # Cam2BEV's person (its 3-class mapping: static)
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
    "pedestrian": _SEM["person"],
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
_CLEAR_DAY = Lighting()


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


def polygon_contours(geoms, to_pixel) -> list[np.ndarray]:
    """The rings of (multi)polygons as ``cv2.fillPoly`` contours with 4 fractional bits (``shift=4``).

    ``to_pixel`` maps ``(P, 2)`` coordinates to pixel coordinates (pixel centres at integers).
    Exterior and interior rings are all returned, so OpenCV's even-odd fill honours the holes.
    """
    return RingSet(list(geoms)).contours(to_pixel)


class _Clipmap:
    """Ground colour and semantic class textures around a centre, at one resolution."""

    road_class, road_rgb = _SEM["road"], _ROAD

    def __init__(self, town: Town, centre: tuple[float, float], res: float, half: float, aa: bool, wear=None) -> None:
        self.res = res
        n = int(math.ceil(2 * half / res))
        self.x0 = math.floor((centre[0] - half) / res) * res
        self.y0 = math.floor((centre[1] - half) / res) * res
        self.size = n
        region = box(self.x0, self.y0, self.x0 + n * res, self.y0 + n * res)
        colour = np.empty((n, n, 3), np.uint8)
        colour[:] = np.full((n, 3), _TERRAIN, np.uint8)  # broadcast a row: 100x faster than the 3-tuple
        label = np.full((n, n), _SEM["terrain"], np.uint8)
        line = cv2.LINE_AA if aa else cv2.LINE_8
        if town.walkway_area is not None and not town.walkway_area.is_empty:
            self._fill(colour, label, [town.walkway_area.intersection(region)], _WALKWAY, _SEM["sidewalk"], line)
        road = town.road_area.intersection(region) if town.road_area is not None else Polygon()
        self._fill(colour, label, [road], _ROAD, _SEM["road"], line)
        curb = town.curbs_in(region)
        self._fill(colour, None, curb, _CURB, 0, line)
        self.colour, self.label, self.wet = colour, label, None
        if wear is not None:  # realism.surface: worn paint, patches, tracks, manholes, puddles
            self.wet = draw_worn_road(self, wear, region, line)
            return
        white, yellow = town.paint_in(region)
        self._fill(colour, None, yellow, _YELLOW, 0, line)
        self._fill(colour, None, white, _WHITE, 0, line)

    def to_pixel(self, xy: np.ndarray) -> np.ndarray:
        """World ``(P, 2)`` to this level's pixel coordinates (pixel centres at integers)."""
        return (xy - (self.x0, self.y0)) / self.res - 0.5

    def _contours(self, geoms) -> list[np.ndarray]:
        return polygon_contours(geoms, self.to_pixel)

    def _fill(self, colour, label, geoms, rgb, cls, line) -> None:
        """Fill polygons (holes honoured: OpenCV fills rings even-odd) into the colour and label images."""
        contours = self._contours(geoms)
        if not contours:
            return
        cv2.fillPoly(colour, contours, rgb, lineType=line, shift=4)
        if label is not None:
            cv2.fillPoly(label, contours, int(cls), lineType=cv2.LINE_8, shift=4)

    def lookup(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bilinear colour ``(M, 3)`` and nearest class ``(M,)`` at world points."""
        mx = ((x - self.x0) / self.res - 0.5).astype(np.float32)
        my = ((y - self.y0) / self.res - 0.5).astype(np.float32)
        return remap_points(self.colour, mx, my, cv2.INTER_LINEAR), remap_points(self.label, mx, my, cv2.INTER_NEAREST)

    def wetness(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear wetness in [0, 1] ``(M,)`` at world points (0 without worn surfaces)."""
        if self.wet is None:
            return np.zeros(np.size(x), np.float32)
        mx = ((x - self.x0) / self.res - 0.5).astype(np.float32)
        my = ((y - self.y0) / self.res - 0.5).astype(np.float32)
        return remap_points(self.wet, mx, my, cv2.INTER_LINEAR).astype(np.float32) / 255.0

    def contains(self, x: np.ndarray, y: np.ndarray, margin: float) -> np.ndarray:
        span = self.size * self.res
        return (
            (x > self.x0 + margin)
            & (x < self.x0 + span - margin)
            & (y > self.y0 + margin)
            & (y < self.y0 + span - margin)
        )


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

    def __init__(self, town: Town, cfg: RenderConfig = RenderConfig(), world: World | None = None) -> None:
        """``world``: the realistic world's layers of ``town`` (terrain, wear, traffic, lamps, shadows);
        ``None`` renders the flat world exactly as before."""
        self.town, self.cfg, self.world = town, cfg, world

    def _clipmap(self, level: int, ego_xy: tuple[float, float]) -> _Clipmap:
        """Level ``level`` of the ground texture around the ego. Its centre is snapped to a grid of a
        quarter of its half extent (and the extent enlarged by that), so consecutive frames share it
        and a texture is a pure function of the snapped centre: caching cannot change any output."""
        res, half = self.cfg.levels[level]
        step = half / 4
        centre = (round(ego_xy[0] / step) * step, round(ego_xy[1] / step) * step)
        wear = self.world.wear if self.world is not None else None
        key = (id(self.town), level, res, half, centre, id(wear))
        hit = _CLIPMAPS.get(key)
        if hit is None or hit[0] is not self.town or hit[2] is not wear:
            while len(_CLIPMAPS) >= _CLIPMAP_CACHE_SIZE:
                _CLIPMAPS.pop(next(iter(_CLIPMAPS)))
            hit = (self.town, _Clipmap(self.town, centre, res, half + step, aa=True, wear=wear), wear)
            _CLIPMAPS[key] = hit
        return hit[1]

    def render(
        self,
        global_T_ego: np.ndarray,
        rig: Rig,
        t: float = 0.0,
        lighting: Lighting = _CLEAR_DAY,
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
        source = self.town.boxes_at(t) if self.world is None else self.world.boxes_at(t)
        boxes = [b for b in source if math.hypot(b.x - ego_xy[0], b.y - ego_xy[1]) < self.cfg.box_range_m]
        if self.world is not None:  # nothing moving drives through the ego car (denser traffic)
            boxes = [b for b in boxes if b.kind not in _MOVERS or not _on_ego(b, global_T_ego)]
        corners = _box_corners(boxes) if boxes else np.zeros((0, 8, 3))
        frame = None
        if self.world is not None:
            shadow = None
            if self.world.shadows and lighting.casts_shadows and boxes:
                z = float(global_T_ego[2, 3])
                shadow = ShadowMap(corners, lighting.sun, ego_xy, 80.0, (z - 10.0, z + 25.0))
            frame = {"shadow": shadow, "pose": global_T_ego, "kinds": np.array([b.kind for b in boxes])}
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
                frame,
            )
            noise = self.cfg.noise_std if self.world is None or lighting.noise_std is None else lighting.noise_std
            if noise > 0:  # in place: the same float32 operations, no temporaries
                noisy = rng.standard_normal(rgb.shape, dtype=np.float32)
                noisy *= noise
                noisy += rgb
                rgb = noisy
            rgb += 0.5  # rgb is this camera's own buffer (from _camera): changed in place
            out["images"].append(np.clip(rgb, 0, 255, out=rgb).astype(np.uint8))
            out["semantic"].append(sem)
            out["depth"].append(dep)
        result = {"images": np.stack(out["images"])}
        if semantic:
            result["semantic"] = np.stack(out["semantic"])
        if depth:
            result["depth"] = np.stack(out["depth"])
        return result

    def _camera(self, global_T_cam, k, size_hw, maps, boxes, light, want_sem, want_depth, frame=None):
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

        if self.world is None:  # the flat world, exactly as before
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
            ground_rgb, ground_sem, _ = _texture(maps, gx, gy, footprint)
            colour[gi] = ground_rgb * (0.55 + 0.45 * max(light.sun[2], 0.0))
            sem[gi] = ground_sem
        else:
            self._ground(
                origin, np.stack([dx, dy, dz], 1), xn, yn, k[0, 0] * ss, maps, light, frame, depth, colour, sem
            )

        # objects: a face-id buffer drawn far to near, then exact depth per pixel from the face plane
        if len(boxes[0]):
            self._draw_boxes(global_T_cam, k, ss, (h, w), boxes, light, xn, yn, depth, colour, sem, frame)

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

    def _ground(self, origin, d, xn, yn, focal, maps, light, frame, depth, colour, sem) -> None:
        """The realistic world's ground: rays meet the terrain (or z = 0 without one), textures with
        wear, sun with cast shadows, lamps and headlights, wet sheen and haze (module docstrings of
        terrain, surface, lighting, shadows)."""
        terrain = self.world.terrain
        if terrain is None:
            gi = np.flatnonzero(d[:, 2] < -1e-6)
            tg = -origin[2] / d[gi, 2]
        else:
            t, hit = terrain.intersect(origin, d, t_max=300.0)
            # rays down towards a horizon beyond 300 m: the distant ground at the end of their range
            far = ~hit & (d[:, 2] < -1e-6)
            t[far], hit = 300.0, hit | far
            gi = np.flatnonzero(hit)
            tg = t[gi]
        rays = d[gi].astype(np.float64)
        points = origin[None] + tg[:, None] * rays
        if terrain is None:
            normals = np.tile([0.0, 0.0, 1.0], (gi.size, 1))
        else:
            _, hx, hy = terrain.sample(points[:, 0], points[:, 1])
            normals = terrain.normals(hx, hy)
        depth[gi] = tg
        ray_len = np.sqrt(xn[gi] ** 2 + yn[gi] ** 2 + 1).astype(np.float64)
        cos_inc = np.abs(np.einsum("mc,mc->m", rays, normals)) / ray_len
        footprint = (tg * ray_len / focal * np.sqrt(1 / np.maximum(cos_inc, 1e-3))).astype(np.float32)
        albedo, ground_sem, puddle = _texture(maps, points[:, 0], points[:, 1], footprint)
        if self.world.wear is not None:
            road = np.flatnonzero(ground_sem == _SEM["road"])
            albedo[road] *= grain(points[road, 0], points[road, 1], footprint[road], self.world.wear.noise_seed)[
                :, None
            ]
        lit = frame["shadow"].lit(points) if frame["shadow"] is not None else np.ones(gi.size, np.float32)
        rgb = shade(albedo, points, normals, lit, light, self.world.lamps, frame["pose"], box=False)
        wet = np.where(ground_sem == _SEM["road"], np.clip(light.wet + puddle * (0.6 + 0.4 * light.wet), 0, 1), 0)
        some = np.flatnonzero(wet > 0.01)
        if some.size:
            rgb[some] = wet_sheen(rgb[some], rays[some], normals[some], wet[some].astype(np.float32), light)
        colour[gi] = fog(rgb, tg * ray_len, light)
        sem[gi] = ground_sem

    def _draw_boxes(self, global_T_cam, k, ss, hw, boxes, light, xn, yn, depth, colour, sem, frame=None) -> None:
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
        if frame is None:  # the flat world
            lambert = np.clip(world_n @ np.array(light.sun), 0, 1)
            colour[hit] = box_rgb[bi[face]] * (0.45 + 0.55 * lambert)[:, None]
        else:
            rays = np.stack([xn[hit], yn[hit], np.ones(hit.size, np.float32)], 1).astype(np.float64)
            points = global_T_cam[:3, 3] + (z[:, None] * rays) @ global_T_cam[:3, :3].T
            lit = frame["shadow"].lit(points) if frame["shadow"] is not None else np.ones(hit.size, np.float32)
            rgb = shade(box_rgb[bi[face]], points, world_n, lit, light, self.world.lamps, frame["pose"], box=True)
            if light.headlights > 0:  # vehicles' own lights: front faces white, rear faces red
                kind = frame["kinds"][bi[face]]
                lamp = np.isin(kind, ("vehicle", "truck"))
                front, rear = lamp & (fi[face] == 3), lamp & (fi[face] == 1)
                rgb[front] += light.headlights * np.array([150, 148, 135], np.float32)
                rgb[rear] += light.headlights * np.array([120, 8, 8], np.float32)
            colour[hit] = fog(rgb, z * np.sqrt(rays[:, 0] ** 2 + rays[:, 1] ** 2 + 1.0), light)  # |ray| (z = 1)
        sem[hit] = box_sem[bi[face]]


_MOVERS = ("vehicle", "truck", "pedestrian")


def _on_ego(b: Box3D, global_T_ego: np.ndarray) -> bool:
    """Whether box ``b`` overlaps the ego car (x -1.0..4.0 m, y +-1.0 m in the ego frame, with margins)."""
    rel = np.linalg.solve(global_T_ego, np.array([b.x, b.y, global_T_ego[2, 3], 1.0]))[:2]
    reach = max(b.length, b.width) / 2
    return -1.5 - reach < rel[0] < 4.5 + reach and abs(rel[1]) < 1.3 + reach


def _texture(maps, gx, gy, footprint):
    """Ground colour ``(M, 3)``, class ``(M,)`` and wetness ``(M,)`` at world points from the finest
    clipmap level whose texels are not smaller than each pixel's ``footprint`` (metres)."""
    ground_rgb = np.empty((gx.size, 3), np.float32)
    ground_rgb[:] = _TERRAIN  # beyond the coarsest level
    ground_sem = np.full(gx.size, _SEM["terrain"], np.uint8)
    wet = np.zeros(gx.size, np.float32)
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
            if m.wet is not None:
                wet[idx] = m.wetness(gx[idx], gy[idx])
        todo = todo[~pick]
    return ground_rgb, ground_sem, wet


def _mode(labels: np.ndarray, ss: int, classes: int) -> np.ndarray:
    """Most frequent label in every ``ss x ss`` block (the semantic image at output size)."""
    if ss == 1:
        return labels
    h, w = labels.shape[0] // ss, labels.shape[1] // ss
    blocks = labels.reshape(h, ss, w, ss).transpose(0, 2, 1, 3).reshape(h, w, ss * ss)
    counts = (blocks[..., None] == np.arange(classes, dtype=labels.dtype)).sum(axis=2)
    return counts.argmax(axis=-1)
