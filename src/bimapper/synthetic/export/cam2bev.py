"""Write synthetic-world splits in the Cam2BEV 1_FRLR layout, so the Cam2BEV path runs end to end here.

For every frame: the four cameras of the ``cam2bev-1_FRLR`` rig rendered as semantic images in the
Cam2BEV palette (964 x 604), and the top-down BEV label (604 x 964 at 0.0732517 m/px, the rig's
``bev_ground_truth`` geometry, ego forward = +column, ego left = -row) drawn from the town map and the
objects: terrain, sidewalk, road (road_segment + lane area, markings included), then object
footprints by increasing top height (cars, trucks, buildings, poles, trees). ``bev+occlusion/`` marks
cells no camera sees in (150, 150, 150) by the rules of Cam2BEV's occlusion script (a 2-D ray cast on
the label from each camera over its horizontal field of view, :func:`occlusion_mask`). The rig is
fixed (no calibration jitter or body motion), as in Cam2BEV.

    OUT/{train,val}/{front,rear,left,right,bev,bev+occlusion}/<scene:04d>_<frame:03d>.png
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import shapely

from bimapper.cam2bev.labels import LabelGeometry
from bimapper.cam2bev.palette import PALETTE, colour_key
from bimapper.config import Config, with_overrides
from bimapper.errors import BimapperError, ConfigError
from bimapper.files import check_name, inside
from bimapper.geometry import FlatPose
from bimapper.progress import progress
from bimapper.rigs import Rig
from bimapper.synthetic.dataset import cached_town, scene_of
from bimapper.synthetic.render import Renderer, polygon_contours

__all__ = ["export_cam2bev", "export_config", "bev_label", "occlusion_mask"]

_COLOUR = {name: rgb for rgb, (name, _) in PALETTE.items()}
_BOX_COLOUR = {
    "vehicle": _COLOUR["car"],
    "truck": _COLOUR["truck"],
    "building": _COLOUR["building"],
    "pole": _COLOUR["pole"],
    "tree_trunk": _COLOUR["vegetation"],
    "tree_crown": _COLOUR["vegetation"],
}
_OCCLUDED = (150, 150, 150)
# Cam2BEV's occlusion classes: blocking objects are seen whole; a car lets the ray go on (only tall
# objects behind it are seen, and no second car), any other blocking class stops it.
_BLOCKING = ("building", "wall", "car", "truck", "bus", "caravan", "trailer", "train")
_SEE_THROUGH = "car"
_TALL = ("vegetation",)
EXPORT_VERSION = 2  # 1: only the blocking cell nearest each camera seen (until 2026-12-18)


def _fill(image: np.ndarray, geoms, colour, to_pixel) -> None:
    """Fill (multi)polygons given in global metres into ``image`` (holes honoured)."""
    contours = polygon_contours(geoms, to_pixel)
    if contours:
        cv2.fillPoly(image, contours, colour, lineType=cv2.LINE_8, shift=4)


def bev_label(town, global_T_ego: np.ndarray, t: float, geom: LabelGeometry) -> np.ndarray:
    """``(H, W, 3)`` palette label of the frame (RGB, no occlusion)."""
    flat = FlatPose.of(global_T_ego)
    tx, ty = flat.tx, flat.ty
    r, (u0, v0) = geom.metres_per_pixel, geom.origin_uv

    def to_pixel(xy: np.ndarray) -> np.ndarray:  # global (X, Y) -> label pixel coordinates (centres at integers)
        ego = flat.to_ego(xy)
        return np.stack([ego[:, 0] / r + u0 - 0.5, v0 - ego[:, 1] / r - 0.5], 1)

    h, w = geom.image_size_hw
    half = math.hypot(w * r, h * r) / 2 + 5
    region = shapely.box(tx - half, ty - half, tx + half, ty + half)
    image = np.empty((h, w, 3), np.uint8)
    image[:] = _COLOUR["terrain"]
    if town.walkway_area is not None:
        _fill(image, [town.walkway_area.intersection(region)], _COLOUR["sidewalk"], to_pixel)
    if town.road_area is not None:
        _fill(image, [town.road_area.intersection(region)], _COLOUR["road"], to_pixel)
    boxes = [b for b in town.boxes_at(t) if b.footprint().intersects(region)]
    for b in sorted(boxes, key=lambda b: b.z0 + b.height):
        _fill(image, [b.footprint()], _BOX_COLOUR[b.kind], to_pixel)
    return image


def occlusion_mask(label: np.ndarray, rig: Rig, geom: LabelGeometry, bins: int = 2048) -> np.ndarray:
    """``(H, W)`` bool: cells of the ``(H, W, 3)`` RGB ``label`` that no camera of ``rig`` sees.

    Cam2BEV's rules, from each camera's position over its horizontal field of view: walking a ray out,
    every cell is seen until the ray meets a blocking object, which is seen whole (its 4-connected
    region of one colour). A car lets the ray go on, but behind it only tall cells (vegetation) are
    seen and further cars are not; any other blocking class (building, truck, ...) ends the ray, so a
    building behind a car is seen whole and nothing behind it. Rays: ``bins`` per camera, sampled every
    half pixel; a cell belongs to the ray nearest its direction.
    """
    h, w = geom.image_size_hw
    assert label.shape == (h, w, 3), label.shape
    r, (u0, v0) = geom.metres_per_pixel, geom.origin_uv
    key = colour_key(label)

    def of(names) -> np.ndarray:
        return np.isin(key, colour_key([_COLOUR[n] for n in names]))

    # one id per 4-connected region of one blocking colour (0 = not blocking)
    objects = np.zeros((h, w), np.int64)
    for name in _BLOCKING:
        _, ids = cv2.connectedComponents(of((name,)).astype(np.uint8), connectivity=4)
        objects[ids > 0] = ids[ids > 0] + objects.max()
    car, tall = of((_SEE_THROUGH,)), of(_TALL)
    stop = (objects > 0) & ~car
    vv, uu = np.mgrid[0:h, 0:w]
    px, py = uu + 0.5, vv + 0.5  # pixel centres, in pixel units (x along columns, y along rows)
    visible = np.zeros((h, w), bool)
    seen_objects = [np.zeros(1, np.int64)]
    steps = np.arange(0.0, math.hypot(h, w), 0.5)
    for cam in rig.cameras:
        cu, cv_ = cam.ego_T_cam[0, 3] / r + u0, v0 - cam.ego_T_cam[1, 3] / r
        axis = cam.ego_T_cam[:3, 2]
        yaw = math.atan2(-axis[1], axis[0])  # in label pixel axes (rows point to ego right)
        half_fov = math.atan((rig.image_size_hw[1] / 2) / cam.intrinsics[0, 0])
        angles = yaw + np.linspace(-half_fov, half_fov, bins)
        ru = cu + np.cos(angles)[:, None] * steps  # (bins, steps) ray samples
        rv = cv_ + np.sin(angles)[:, None] * steps
        inside = (ru >= 0) & (ru < w) & (rv >= 0) & (rv < h)
        iu, iv = np.where(inside, ru, 0).astype(int), np.where(inside, rv, 0).astype(int)
        hit_car, hit_stop = inside & car[iv, iu], inside & stop[iv, iu]
        i_car = np.where(hit_car.any(1), hit_car.argmax(1), len(steps))  # (bins,) first car sample
        i_stop = np.where(hit_stop.any(1), hit_stop.argmax(1), len(steps))  # (bins,) first stopping sample
        rays, last = np.arange(bins), len(steps) - 1
        for i, hits in ((i_car.clip(max=last), i_car < i_stop), (i_stop.clip(max=last), i_stop <= last)):
            seen_objects.append(objects[iv[rays, i], iu[rays, i]][hits])  # the objects each ray sees whole
        far = np.append(steps, np.inf)
        d_car, d_stop = far[np.minimum(i_car, i_stop)], far[i_stop]  # (bins,) ray ranges
        dang = np.arctan2(py - cv_, px - cu) - yaw
        dang = (dang + math.pi) % (2 * math.pi) - math.pi
        dist = np.hypot(px - cu, py - cv_)
        in_fov = np.abs(dang) <= half_fov
        b = np.clip(np.round((dang + half_fov) / (2 * half_fov) * (bins - 1)).astype(int), 0, bins - 1)
        visible |= in_fov & ((dist < d_car[b]) | (tall & (dist < d_stop[b])))
    seen = np.unique(np.concatenate(seen_objects))
    visible |= np.isin(objects, seen[seen > 0])
    return ~visible


def export_config(cfg: Config) -> Config:
    """``cfg`` as the export renders it: the Cam2BEV rig, fixed (no calibration jitter or body motion)."""
    return with_overrides(
        cfg, ["data.rig=cam2bev-1_FRLR", "data.synthetic.calibration_jitter=false", "data.synthetic.body_motion=false"]
    )


def export_cam2bev(cfg: Config, out: str | Path, splits: tuple[str, ...] = ("train", "val")) -> int:
    """Export ``splits`` of the synthetic world (scenes x frames of ``cfg``) to ``out``; returns the sample count."""
    if cfg.data.dataset != "synthetic":
        raise ConfigError(f"data.dataset: export-cam2bev exports the synthetic world, not '{cfg.data.dataset}'")
    cfg = export_config(cfg)
    geom = LabelGeometry.from_rig(cfg.data.rig)
    out = Path(out)
    sc = cfg.data.synthetic
    total = sum(sc.scenes[s] for s in splits) * sc.frames
    count = 0
    with progress(total=total, desc="export-cam2bev", unit="sample") as bar:
        for split in splits:
            for s in range(sc.scenes[split]):
                scene = scene_of(cfg, split, s)
                rig, town = scene.rig, cached_town(cfg.seed, split, scene.town_index)
                renderer = Renderer(town)
                folders = {
                    c: inside(out, Path(split) / check_name(c, "camera name"), "export-cam2bev")
                    for c in (*rig.camera_names, "bev", "bev+occlusion")
                }
                for f in folders.values():
                    f.mkdir(parents=True, exist_ok=True)
                for frame in range(sc.frames):
                    name = f"{s:04d}_{frame:03d}.png"
                    pose, t = scene.poses[frame], float(scene.times[frame])
                    sem = renderer.render(pose, rig, t, semantic=True)["semantic"]
                    for i, cam in enumerate(rig.camera_names):
                        _write(folders[cam] / name, sem[i])
                    label = bev_label(town, pose, t, geom)
                    _write(folders["bev"] / name, label)
                    label[occlusion_mask(label, rig, geom)] = _OCCLUDED
                    _write(folders["bev+occlusion"] / name, label)
                    count += 1
                    bar.update()
    return count


def _write(path: Path, rgb: np.ndarray) -> None:
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise BimapperError(f"cannot write {path}")
