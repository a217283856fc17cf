"""Write synthetic-world splits as a nuScenes-format dataset that the official devkit loads.

Three steps: :func:`plan_export` decides what is exported (scenes and their nuScenes names, towns and
their map locations, the coordinate offset) and refuses what the devkit cannot load;
``_Tables`` builds the devkit's table rows scene by scene; ``_SampleFiles`` writes the camera JPEGs
and LIDAR files. :func:`export_nuscenes` runs them and writes the maps and the tables.

Layout under ``out`` (docs/nuscenes.md)::

    v1.0-mini/*.json                       the 13 devkit tables
    samples/CAM_*/<log>__<CAM>__<us>.jpg   1600 x 900 camera JPEGs, named like nuScenes
    samples/LIDAR_TOP/<log>__LIDAR_TOP__<us>.pcd.bin   zero-point sweeps (the ego pose lives there)
    maps/<token>.png                       drivable-area mask at 10 px/m (the devkit's map table)
    maps/expansion/<location>.json         the town as a map-expansion v1.3 file
    bimapper_export.json                   what was exported: config, scene and town names, offset

The devkit knows four map names and only the official scene names in ``create_splits_scenes``:
synthetic train scenes take the ``mini_train`` names, val scenes the ``mini_val`` names, and each
town one of the four locations, so an export holds at most 8 + 2 scenes and 4 towns. Towns and
poses are shifted by one ``offset`` so that every map coordinate is positive (the devkit's map mask
assumes it); the ground truth does not depend on it.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from shapely.geometry import LineString, Polygon
from shapely.ops import unary_union

from bimapper.config import Config, config_to_yaml, with_overrides
from bimapper.errors import BimapperError, ConfigError
from bimapper.files import check_name, inside
from bimapper.geometry import rotation_to_quaternion
from bimapper.maps import MapSource
from bimapper.nuscenes.checks import MAP_NAMES
from bimapper.progress import progress
from bimapper.synthetic.dataset import render_sample, scene_of, synthetic_map
from bimapper.synthetic.scene import Scene
from bimapper.synthetic.town import town_map_id

__all__ = ["EXPORT_SCENES", "VERSION", "ExportPlan", "export_config", "export_nuscenes", "plan_export"]

VERSION = "v1.0-mini"
EXPORT_SCENES = {
    "train": (
        "scene-0061",
        "scene-0553",
        "scene-0655",
        "scene-0757",
        "scene-0796",
        "scene-1077",
        "scene-1094",
        "scene-1100",
    ),
    "val": ("scene-0103", "scene-0916"),
}
_LIDAR = "LIDAR_TOP"
_T0 = 1_532_402_927_000_000  # microseconds, July 2018 like the real logs
_MASK_RES = 0.1  # metres per pixel of the devkit map mask


def _token(*parts: object) -> str:
    return hashlib.sha1("/".join(map(str, parts)).encode()).hexdigest()[:32]


def _rot_trans(T: np.ndarray) -> tuple[list[float], list[float]]:
    q = rotation_to_quaternion(torch.from_numpy(np.ascontiguousarray(T[:3, :3])))
    return [float(v) for v in q], [float(v) for v in T[:3, 3]]


class _MapWriter:
    """Builds one map-expansion v1.3 JSON from a map source (plus an offset)."""

    def __init__(self, offset: np.ndarray, name: str) -> None:
        self.offset, self.name = offset, name
        self.tables: dict[str, Any] = {
            k: []
            for k in (
                "node",
                "line",
                "polygon",
                "drivable_area",
                "road_segment",
                "road_block",
                "lane",
                "ped_crossing",
                "walkway",
                "stop_line",
                "carpark_area",
                "road_divider",
                "lane_divider",
                "traffic_light",
                "lane_connector",
            )
        }
        self.tables.update(version="1.3", arcline_path_3={}, connectivity={})

    def _nodes(self, coords) -> list[str]:
        tokens = []
        for x, y in coords:
            t = _token(self.name, "node", len(self.tables["node"]))
            self.tables["node"].append({"token": t, "x": float(x + self.offset[0]), "y": float(y + self.offset[1])})
            tokens.append(t)
        return tokens

    def polygon(self, poly: Polygon) -> str:
        t = _token(self.name, "polygon", len(self.tables["polygon"]))
        holes = [{"node_tokens": self._nodes(list(r.coords)[:-1])} for r in poly.interiors]
        self.tables["polygon"].append(
            {"token": t, "exterior_node_tokens": self._nodes(list(poly.exterior.coords)[:-1]), "holes": holes}
        )
        return t

    def line(self, line: LineString) -> str:
        t = _token(self.name, "line", len(self.tables["line"]))
        self.tables["line"].append({"token": t, "node_tokens": self._nodes(line.coords)})
        return t

    def add(self, layer: str, geom) -> None:
        for part in getattr(geom, "geoms", [geom]):
            t = _token(self.name, layer, len(self.tables[layer]))
            if layer in ("road_divider", "lane_divider"):
                rec = {"token": t, "line_token": self.line(part)}
                rec.update({"road_segment_token": None} if layer == "road_divider" else {"lane_divider_segments": []})
            else:
                rec = {"token": t, "polygon_token": self.polygon(part)}
                if layer == "road_segment":
                    rec.update(is_intersection=False, drivable_area_token="")
                elif layer == "lane":
                    rec.update(
                        lane_type="CAR",
                        from_edge_line_token=None,
                        to_edge_line_token=None,
                        left_lane_divider_segments=[],
                        right_lane_divider_segments=[],
                    )
                elif layer == "ped_crossing":
                    rec.update(road_segment_token=None)
            self.tables[layer].append(rec)


def _write_map(source, offset: np.ndarray, name: str, out: Path) -> tuple[list[float], str]:
    """Write ``maps/expansion/<name>.json`` and the mask PNG; returns (canvas_edge, mask filename)."""
    writer = _MapWriter(offset, name)
    for layer in source.layers:
        for g in source.geometries(layer):
            writer.add(layer, g)
    drivable = unary_union(source.geometries("road_segment"))
    writer.tables["drivable_area"] = [
        {
            "token": _token(name, "drivable_area"),
            "polygon_tokens": [writer.polygon(p) for p in getattr(drivable, "geoms", [drivable])],
        }
    ]
    xmax, ymax = source.bounds[2] + offset[0], source.bounds[3] + offset[1]
    canvas = [float(math.ceil(xmax + 50.0)), float(math.ceil(ymax + 50.0))]
    writer.tables["canvas_edge"] = canvas
    (out / "maps" / "expansion").mkdir(parents=True, exist_ok=True)
    (out / "maps" / "expansion" / f"{name}.json").write_text(json.dumps(writer.tables))
    h, w = int(round(canvas[1] / _MASK_RES)), int(round(canvas[0] / _MASK_RES))
    mask = np.zeros((h, w), np.uint8)
    for p in getattr(drivable, "geoms", [drivable]):
        xy = np.asarray(p.exterior.coords) + offset[:2]
        px = np.stack([xy[:, 0] / _MASK_RES, h - xy[:, 1] / _MASK_RES], 1)  # MapMask: row 0 is the top (max y)
        cv2.fillPoly(mask, [np.round(px).astype(np.int32)], 255)
    filename = f"maps/{_token(name, 'mask')}.png"
    cv2.imwrite(str(out / filename), mask)
    return canvas, filename


TABLES = (
    "category",
    "attribute",
    "instance",
    "sample_annotation",
    "sensor",
    "calibrated_sensor",
    "ego_pose",
    "log",
    "scene",
    "sample",
    "sample_data",
    "map",
)


def export_config(
    cfg: Config,
    train_scenes: int | None = None,
    val_scenes: int | None = None,
    train_towns: int | None = None,
    frames: int | None = None,
) -> Config:
    """``cfg`` cut to what one export can hold (at most 8 train and 2 val scenes, 3 train towns and 1
    val town by default; explicit counts are taken as given and checked by :func:`plan_export`)."""
    sc = cfg.data.synthetic
    train = train_scenes if train_scenes is not None else min(sc.scenes["train"], len(EXPORT_SCENES["train"]))
    val = val_scenes if val_scenes is not None else min(sc.scenes["val"], len(EXPORT_SCENES["val"]))
    towns = train_towns if train_towns is not None else min(sc.towns["train"], 3)
    overrides = [
        f"data.synthetic.scenes.train={train}",
        f"data.synthetic.scenes.val={val}",
        f"data.synthetic.towns.train={towns}",
        f"data.synthetic.towns.val={min(sc.towns['val'], 1)}",
    ]
    if frames is not None:
        overrides.append(f"data.synthetic.frames={frames}")
    return with_overrides(cfg, overrides)


@dataclass(frozen=True)
class ExportPlan:
    """What one export holds: ``scenes`` as (split, synthetic scene, nuScenes scene name), the towns
    (split, town index) with their devkit ``location`` and map ``sources``, the ``offset`` that makes
    every map coordinate positive, the camera channels, and ``native`` (``cfg`` rendering at the rig's
    own image size, without caches)."""

    cfg: Config
    native: Config
    scenes: list[tuple[str, int, str]]
    towns: list[tuple[str, int]]
    location: dict[tuple[str, int], str]
    sources: dict[tuple[str, int], MapSource]
    offset: np.ndarray
    cameras: list[str]


def plan_export(cfg: Config, splits: tuple[str, ...] = ("train", "val")) -> ExportPlan:
    """Decide what :func:`export_nuscenes` writes; ConfigError naming the key for what the devkit
    cannot load (another dataset, more scenes than nuScenes-mini names, more than 4 towns, non-nuScenes
    camera channels)."""
    if cfg.data.dataset != "synthetic":
        raise ConfigError(f"data.dataset: export-nuscenes exports the synthetic world, not '{cfg.data.dataset}'")
    sc = cfg.data.synthetic
    scenes: list[tuple[str, int, str]] = []
    for split in splits:
        if split not in EXPORT_SCENES:
            raise ConfigError(f"export-nuscenes: split '{split}' has no nuScenes-mini counterpart (train, val)")
        names = EXPORT_SCENES[split]
        if sc.scenes[split] > len(names):
            raise ConfigError(
                f"data.synthetic.scenes.{split}: {sc.scenes[split]} scenes, but nuScenes-mini has only "
                f"{len(names)} {split} scene names ({', '.join(names)})"
            )
        scenes += [(split, s, names[s]) for s in range(sc.scenes[split])]
    towns = sorted({(split, scene_of(cfg, split, s).town_index) for split, s, _ in scenes})
    if len(towns) > len(MAP_NAMES):
        raise ConfigError(
            f"data.synthetic.towns: the export uses {len(towns)} towns, the devkit knows only "
            f"{len(MAP_NAMES)} map names; lower data.synthetic.towns (train + val <= 4)"
        )
    sources = {t: synthetic_map(town_map_id(cfg.seed, *t)) for t in towns}
    lo = np.min([s.bounds[:2] for s in sources.values()], axis=0)
    offset = np.array([max(0.0, math.ceil(50.0 - lo[0])), max(0.0, math.ceil(50.0 - lo[1])), 0.0])
    rig = scene_of(cfg, *scenes[0][:2]).rig
    cams = list(rig.camera_names)
    if any(not c.startswith("CAM_") for c in cams):
        raise ConfigError(f"data.rig: export-nuscenes needs nuScenes camera channels (CAM_*), got {cams}")
    native = with_overrides(
        cfg,
        [
            f"data.image_size_hw=[{rig.image_size_hw[0]},{rig.image_size_hw[1]}]",
            "data.synthetic.ipm_size_hw=null",
            "data.synthetic.cache=null",
        ],
    )
    location = {t: MAP_NAMES[i] for i, t in enumerate(towns)}
    return ExportPlan(cfg, native, scenes, towns, location, sources, offset, cams)


class _SampleFiles:
    """Writes one keyframe's sensor files under ``out/samples/<channel>/`` as nuScenes names them."""

    def __init__(self, out: Path, channels: list[str], quality: int) -> None:
        self.out, self.quality = out, quality
        for ch in channels:
            inside(out, Path("samples") / check_name(ch, "camera channel"), "export-nuscenes").mkdir(
                parents=True, exist_ok=True
            )

    def lidar(self, logfile: str, us: int) -> tuple[str, str, int, int]:
        """A zero-point sweep (the ego pose lives there); returns (filename, format, height, width)."""
        filename = f"samples/{_LIDAR}/{logfile}__{_LIDAR}__{us}.pcd.bin"
        (self.out / filename).write_bytes(b"")
        return filename, "pcd", 0, 0

    def camera(self, ch: str, logfile: str, us: int, rgb_chw: np.ndarray) -> tuple[str, str, int, int]:
        """A camera JPEG from ``(3, H, W)`` RGB; returns (filename, format, height, width)."""
        filename = f"samples/{ch}/{logfile}__{ch}__{us}.jpg"
        bgr = cv2.cvtColor(rgb_chw.transpose(1, 2, 0), cv2.COLOR_RGB2BGR)
        target = inside(self.out, filename, "export-nuscenes")
        if not cv2.imwrite(str(target), bgr, [cv2.IMWRITE_JPEG_QUALITY, self.quality]):
            raise BimapperError(f"export-nuscenes: cannot write {target}")
        return filename, "jpg", *bgr.shape[:2]


class _Tables:
    """The devkit's table rows, built scene by scene (``tables[name]`` is the list of one JSON file)."""

    def __init__(self, plan: ExportPlan) -> None:
        self.plan = plan
        self.tables: dict[str, list] = {k: [] for k in TABLES}
        t = self.tables
        t["visibility"] = [
            {"token": str(i + 1), "level": lv, "description": f"visibility of whole object is {lv}"}
            for i, lv in enumerate(("v0-40", "v40-60", "v60-80", "v80-100"))
        ]
        for ch in (*plan.cameras, _LIDAR):
            t["sensor"].append(
                {"token": _token("sensor", ch), "channel": ch, "modality": "lidar" if ch == _LIDAR else "camera"}
            )
        self.log_of_town: dict[tuple[str, int], list[str]] = {k: [] for k in plan.towns}

    def _calibration(self, split: str, s: int, scene: Scene) -> dict[str, str]:
        """Calibrated-sensor rows of a scene's cameras and LIDAR; returns channel -> row token."""
        t, cs_token = self.tables, {}
        for cam in scene.rig.cameras:
            rot, trans = _rot_trans(cam.ego_T_cam)
            cs_token[cam.name] = _token("cs", split, s, cam.name)
            t["calibrated_sensor"].append(
                {
                    "token": cs_token[cam.name],
                    "sensor_token": _token("sensor", cam.name),
                    "translation": trans,
                    "rotation": rot,
                    "camera_intrinsic": cam.intrinsics.tolist(),
                }
            )
        cs_token[_LIDAR] = _token("cs", split, s, _LIDAR)
        t["calibrated_sensor"].append(
            {
                "token": cs_token[_LIDAR],
                "sensor_token": _token("sensor", _LIDAR),
                "translation": [0.943713, 0.0, 1.84023],
                "rotation": [0.7071, 0.0, 0.0, 0.7071],
                "camera_intrinsic": [],
            }
        )
        return cs_token

    def add_scene(self, split: str, s: int, scene_name: str, files: _SampleFiles, bar=None) -> None:
        """Render scene ``s`` of ``split`` and add its log, calibration, samples, poses and sample data."""
        plan, t, frames = self.plan, self.tables, self.plan.cfg.data.synthetic.frames
        scene = scene_of(plan.cfg, split, s)
        town = (split, scene.town_index)
        logfile = f"n015-synth-{plan.cfg.seed}-{split}-{s:04d}"
        log_token = _token("log", split, s)
        self.log_of_town[town].append(log_token)
        t["log"].append(
            {
                "token": log_token,
                "logfile": logfile,
                "vehicle": "n015",
                "date_captured": "2018-07-24",
                "location": plan.location[town],
            }
        )
        cs_token = self._calibration(split, s, scene)
        scene_token = _token("scene", split, s)
        sample_tokens = [_token("sample", split, s, f) for f in range(frames)]
        last_sd: dict[str, str] = {}
        for f in range(frames):
            raw = render_sample(plan.native, split, s, f)
            us = _T0 + s * 100_000_000 + int(round(float(scene.times[f]) * 1e6))
            pose = raw["ego_pose"].copy()
            pose[:3, 3] += plan.offset
            rot, trans = _rot_trans(pose)
            t["sample"].append(
                {
                    "token": sample_tokens[f],
                    "timestamp": us,
                    "scene_token": scene_token,
                    "prev": sample_tokens[f - 1] if f else "",
                    "next": sample_tokens[f + 1] if f + 1 < frames else "",
                }
            )
            for i, ch in enumerate((*plan.cameras, _LIDAR)):
                sd_token = _token("sd", split, s, f, ch)
                ep_token = _token("ep", split, s, f, ch)
                t["ego_pose"].append({"token": ep_token, "timestamp": us, "rotation": rot, "translation": trans})
                if ch == _LIDAR:
                    filename, fmt, h, w = files.lidar(logfile, us)
                else:
                    filename, fmt, h, w = files.camera(ch, logfile, us, raw["images"][i])
                t["sample_data"].append(
                    {
                        "token": sd_token,
                        "sample_token": sample_tokens[f],
                        "ego_pose_token": ep_token,
                        "calibrated_sensor_token": cs_token[ch],
                        "timestamp": us,
                        "fileformat": fmt,
                        "is_key_frame": True,
                        "height": h,
                        "width": w,
                        "filename": filename,
                        "prev": last_sd.get(ch, ""),
                        "next": "",
                    }
                )
                last_sd[ch] = sd_token
            if bar is not None:
                bar.update()
        t["scene"].append(
            {
                "token": scene_token,
                "log_token": log_token,
                "nbr_samples": frames,
                "first_sample_token": sample_tokens[0],
                "last_sample_token": sample_tokens[-1],
                "name": scene_name,
                "description": f"synthetic world {split} scene {s} ({town_map_id(plan.cfg.seed, *town)})",
            }
        )

    def link_sample_data(self) -> None:
        """Fill every sample-data row's ``next`` from its successor's ``prev``."""
        by_token = {r["token"]: r for r in self.tables["sample_data"]}
        for r in self.tables["sample_data"]:
            if r["prev"]:
                by_token[r["prev"]]["next"] = r["token"]

    def add_map(self, town: tuple[str, int], mask_filename: str) -> None:
        location = self.plan.location[town]
        self.tables["map"].append(
            {
                "token": _token("map", location),
                "category": "semantic_prior",
                "filename": mask_filename,
                "log_tokens": self.log_of_town[town],
            }
        )


def export_nuscenes(
    cfg: Config, out: str | Path, splits: tuple[str, ...] = ("train", "val"), quality: int = 95
) -> dict:
    """Export ``splits`` of the synthetic world of ``cfg`` to ``out``; returns the export description."""
    plan = plan_export(cfg, splits)
    out = Path(out)
    files = _SampleFiles(out, [*plan.cameras, _LIDAR], quality)
    (out / VERSION).mkdir(parents=True, exist_ok=True)
    tables = _Tables(plan)
    with progress(total=len(plan.scenes) * cfg.data.synthetic.frames, desc="export-nuscenes", unit="sample") as bar:
        for split, s, scene_name in plan.scenes:
            tables.add_scene(split, s, scene_name, files, bar)
    tables.link_sample_data()
    for town in plan.towns:
        _, mask = _write_map(plan.sources[town], plan.offset, plan.location[town], out)
        tables.add_map(town, mask)
    for name, rows in tables.tables.items():
        (out / VERSION / f"{name}.json").write_text(json.dumps(rows, indent=0))
    info = {
        "version": VERSION,
        "offset": plan.offset.tolist(),
        "scenes": [{"split": sp, "scene": s, "name": n} for sp, s, n in plan.scenes],
        "towns": {plan.location[k]: town_map_id(cfg.seed, *k) for k in plan.towns},
        "config": config_to_yaml(cfg),
    }
    (out / "bimapper_export.json").write_text(json.dumps(info, indent=1))
    return info
