"""The synthetic-world dataset: samples in the batch schema, rendered on the fly or read from a cache.

A sample is a pure function of ``(seed, split, scene, frame)`` and the config: scene ``s`` of a
split drives in town ``s % towns[split]`` of that split (train / val / test towns are disjoint);
its rig is the configured rig with the scene's calibration jitter; its lighting and noise come
from seeds of the same tuple. ``meta['map_id']`` names the town; :func:`synthetic_map` rebuilds
the town's map source from it (samples never carry map objects).

On-disk cache (``bimapper synth``, docs/synthetic.md)::

    DIR/dataset.json                                  what was rendered (config, rig, sizes)
    DIR/maps/<map_id>.json                            the town map, layer -> WKT list
    DIR/<split>/<scene:04d>/<frame:03d>/<CAMERA>.png  RGB images (lossless)
    DIR/<split>/<scene:04d>/<frame:03d>/ipm/<CAMERA>.png  optional IPM source images
    DIR/<split>/<scene:04d>/<frame:03d>/sample.json   calibration, pose, meta (written last)
"""

from __future__ import annotations

import functools
import json
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from bimapper.config import Config
from bimapper.config.schema import RealismConfig
from bimapper.data.images import read_rgb
from bimapper.errors import BimapperError, ConfigError, DatasetError
from bimapper.files import check_name, inside, read_json, write_error, write_text_atomic
from bimapper.maps import MapSource
from bimapper.rigs import Rig, load_rig
from bimapper.synthetic.cache_info import check_cache
from bimapper.synthetic.lighting import Lighting
from bimapper.synthetic.render import RenderConfig, Renderer
from bimapper.synthetic.scene import Scene, SceneConfig, make_scene
from bimapper.synthetic.town import Town, generate_town, seed_for, town_map_id
from bimapper.synthetic.world import World, make_world

__all__ = [
    "SyntheticDataset",
    "cached_town",
    "cached_world",
    "synthetic_map",
    "town_of_scene",
    "render_sample",
    "sample_geometry",
    "scene_of",
    "sample_dir",
    "write_sample",
    "read_sample",
    "image_sizes",
]

SPLITS = ("train", "val", "test")
_MAP_ID = re.compile(r"^synth-s(\d+)-(train|val|test)-t(\d+)$")


@functools.lru_cache(maxsize=8)
def cached_town(seed: int, split: str, index: int) -> Town:
    """Town ``index`` of ``split`` for world ``seed`` (generated once per process)."""
    return generate_town(seed, split, index)


def synthetic_map(map_id: str) -> MapSource:
    """The map source of a synthetic town from its id (``synth-s<seed>-<split>-t<index>``)."""
    match = _MAP_ID.match(map_id)
    if not match:
        raise BimapperError(f"'{map_id}' is not a synthetic-world map id (expected synth-s<seed>-<split>-t<index>)")
    return cached_town(int(match[1]), match[2], int(match[3])).map


@functools.lru_cache(maxsize=8)
def cached_world(seed: int, split: str, index: int, realism: tuple) -> World | None:
    """The realistic layers of town ``index`` (``realism``: sorted items of
    :meth:`RealismConfig.settings`); ``None`` when every switch is off (the flat world)."""
    settings = dict(realism)
    if not any(settings.get(k) for k in RealismConfig.SWITCHES):
        return None
    return make_world(cached_town(seed, split, index), seed, split, index, realism)


def _realism(cfg: Config) -> tuple:
    return tuple(sorted(cfg.data.synthetic.realism.settings().items()))


@functools.lru_cache(maxsize=64)
def _scene(
    seed: int,
    split: str,
    scene: int,
    towns: int,
    rig_name: str,
    frames: int,
    jitter: bool,
    body: bool,
    rig_ranges: tuple[tuple[str, float, float], ...] = (),
    realism: tuple = (),
) -> Scene:
    cfg = SceneConfig(frames=frames, rig_ranges=rig_ranges)
    if not jitter:
        cfg = replace(
            cfg, jitter_height_m=0.0, jitter_pitch_deg=0.0, jitter_roll_deg=0.0, jitter_yaw_deg=0.0, jitter_focal=0.0
        )
    if not body:
        cfg = replace(cfg, body_pitch_deg=0.0, body_roll_deg=0.0)
    index = scene % towns
    settings = dict(realism)
    world = cached_world(seed, split, index, realism) if realism else None
    terrain = world.terrain if world is not None else None
    pitch = settings["max_pitch_deg"] if settings.get("dynamics") else None
    return make_scene(
        cached_town(seed, split, index), index, load_rig(rig_name), seed, split, scene, cfg, terrain, pitch
    )


def scene_of(cfg: Config, split: str, scene: int) -> Scene:
    """Scene ``scene`` of ``split`` for ``cfg`` (cached): its town index, poses, times and jittered rig."""
    sc = cfg.data.synthetic
    if split not in sc.towns:
        raise ConfigError(f"data.synthetic.towns: no split '{split}'; splits: {', '.join(sc.towns)}")
    rr = sc.rig_randomization
    ranges = rr.ranges() if rr.enabled and split in rr.splits else ()
    realism = _realism(cfg) if sc.realism.any() else ()  # () keeps the flat world's cache keys
    return _scene(
        cfg.seed,
        split,
        scene,
        sc.towns[split],
        cfg.data.rig,
        sc.frames,
        sc.calibration_jitter,
        sc.body_motion,
        ranges,
        realism,
    )


def town_of_scene(cfg: Config, split: str, scene: int) -> Town:
    """The town that scene ``scene`` of ``split`` drives in."""
    return cached_town(cfg.seed, split, scene_of(cfg, split, scene).town_index)


def sample_geometry(cfg: Config, split: str, scene: int, frame: int) -> dict[str, Any]:
    """A sample without images (numpy): ``intrinsics``, ``ego_T_cam``, ``ego_pose`` and ``meta``."""
    sc = scene_of(cfg, split, scene)
    rig = sc.rig.resized(cfg.data.image_size_hw)
    return {
        "intrinsics": rig.intrinsics().numpy(),
        "ego_T_cam": rig.ego_T_cam().numpy(),
        "ego_pose": sc.poses[frame].astype(np.float64),
        "meta": {
            "sample_token": f"synth-s{cfg.seed}-{split}-{scene:04d}-{frame:03d}",
            "map_id": town_map_id(cfg.seed, split, sc.town_index),
            "camera_names": list(rig.camera_names),
            "dataset": "synthetic",
            "split": split,
            "scene": scene,
            "frame": frame,
            "timestamp": frame * SceneConfig.frame_dt,  # seconds since the scene's first keyframe (2 Hz)
        },
    }


def render_sample(cfg: Config, split: str, scene: int, frame: int) -> dict[str, Any]:
    """Render one sample (numpy arrays, no batch axis) of the synthetic world."""
    sample = sample_geometry(cfg, split, scene, frame)
    sc = scene_of(cfg, split, scene)
    seed = cfg.seed
    realism = cfg.data.synthetic.realism
    world = cached_world(seed, split, sc.town_index, _realism(cfg)) if realism.any() else None
    renderer = Renderer(
        cached_town(seed, split, sc.town_index), RenderConfig(supersample=cfg.data.synthetic.supersample), world
    )
    light_rng = np.random.default_rng(seed_for("light", seed, split, scene))
    light = Lighting.weathered(light_rng) if realism.weather else Lighting.random(light_rng)
    pose, t = sample["ego_pose"], float(sc.times[frame])
    rig = sc.rig.resized(cfg.data.image_size_hw)
    out = renderer.render(pose, rig, t, light, noise_seed=seed_for("noise", seed, split, scene, frame))
    sample["images"] = np.ascontiguousarray(out["images"].transpose(0, 3, 1, 2))
    ipm_size = cfg.data.synthetic.ipm_size_hw
    if ipm_size is not None:
        rig_ipm = sc.rig.resized(ipm_size)
        ipm = renderer.render(pose, rig_ipm, t, light, noise_seed=seed_for("noise-ipm", seed, split, scene, frame))
        sample["images_ipm"] = np.ascontiguousarray(ipm["images"].transpose(0, 3, 1, 2))
        sample["intrinsics_ipm"] = rig_ipm.intrinsics().numpy()
    return {
        k: sample[k]
        for k in ("images", "intrinsics", "ego_T_cam", "ego_pose", "images_ipm", "intrinsics_ipm", "meta")
        if k in sample
    }


def sample_dir(root: str | Path, split: str, scene: int, frame: int) -> Path:
    return Path(root) / split / f"{scene:04d}" / f"{frame:03d}"


def _image_name(name: str, ipm: bool = False) -> str:
    """Camera ``name``'s image file within a sample folder; the name is checked to be a plain file
    name, so reading stays inside the folder (writers also resolve the target with ``inside``)."""
    check_name(name, "camera name (it names the image file)")
    return f"ipm/{name}.png" if ipm else f"{name}.png"


def _write_png(path: Path, rgb: np.ndarray) -> None:
    try:
        ok, data = cv2.imencode(
            ".png", cv2.cvtColor(rgb.transpose(1, 2, 0), cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 3]
        )
        if not ok:
            raise BimapperError(f"cannot encode image {path}")
        path.write_bytes(data.tobytes())
    except OSError as exc:
        path.unlink(missing_ok=True)  # a half-written image is not left for a later read
        raise write_error(exc, path, "image") from None


_REPAIR = " (re-run `bimapper synth` / `bimapper demo` with the same settings: it renders such samples again)"


def _read_png(path: Path, size_hw: tuple[int, int] | None) -> np.ndarray:
    rgb = read_rgb(path, "synthetic-cache image", _REPAIR)
    if size_hw is not None and rgb.shape[:2] != tuple(size_hw):
        raise DatasetError(
            f"synthetic-cache image {path} is {rgb.shape[1]} x {rgb.shape[0]} px, the cache's settings say "
            f"{size_hw[1]} x {size_hw[0]}{_REPAIR}"
        )
    return rgb.transpose(2, 0, 1)


def sample_complete(
    folder: Path, sizes_hw: tuple[tuple[int, int] | None, tuple[int, int] | None] = (None, None)
) -> bool:
    """Whether a cached sample folder is one :func:`read_sample` accepts: a readable ``sample.json`` and
    every image it lists present, decodable and of ``sizes_hw`` (images, IPM images; ``None``: any
    size). A killed or truncated write, an empty, corrupt or wrong-size file makes it incomplete;
    ``synth`` renders it again."""
    try:
        _read_folder(folder, *sizes_hw)
    except (BimapperError, OSError, ValueError, KeyError, TypeError):
        return False
    return True


def write_sample(root: str | Path, sample: dict[str, Any]) -> Path:
    """Write a rendered sample into the cache layout; ``sample.json`` last, atomically."""
    meta = sample["meta"]
    folder = sample_dir(root, meta["split"], meta["scene"], meta["frame"])
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(exc, folder / "sample.json", "sample folder") from None
    (folder / "sample.json").unlink(missing_ok=True)  # a sample being rewritten is incomplete until the end
    for i, name in enumerate(meta["camera_names"]):
        _write_png(inside(folder, _image_name(name), "synthetic-cache image"), sample["images"][i])
    record = {
        "intrinsics": sample["intrinsics"].tolist(),
        "ego_T_cam": sample["ego_T_cam"].tolist(),
        "ego_pose": sample["ego_pose"].tolist(),
        "meta": meta,
    }
    if "images_ipm" in sample:
        (folder / "ipm").mkdir(exist_ok=True)
        for i, name in enumerate(meta["camera_names"]):
            _write_png(inside(folder, _image_name(name, ipm=True), "synthetic-cache image"), sample["images_ipm"][i])
        record["intrinsics_ipm"] = sample["intrinsics_ipm"].tolist()
    write_text_atomic(folder / "sample.json", json.dumps(record), "sample record")
    return folder


def _read_folder(
    folder: Path, size_hw: tuple[int, int] | None = None, ipm_hw: tuple[int, int] | None = None
) -> dict[str, Any]:
    path = folder / "sample.json"
    record = read_json(path, "synthetic-cache sample record", _REPAIR)
    names = record["meta"]["camera_names"]
    sample = {
        "images": np.stack([_read_png(folder / _image_name(n), size_hw) for n in names]),
        "intrinsics": np.array(record["intrinsics"], np.float32),
        "ego_T_cam": np.array(record["ego_T_cam"], np.float32),
        "ego_pose": np.array(record["ego_pose"], np.float64),
    }
    if "intrinsics_ipm" in record:
        sample["images_ipm"] = np.stack([_read_png(folder / _image_name(n, ipm=True), ipm_hw) for n in names])
        sample["intrinsics_ipm"] = np.array(record["intrinsics_ipm"], np.float32)
    sample["meta"] = record["meta"]
    return sample


def read_sample(
    root: str | Path,
    split: str,
    scene: int,
    frame: int,
    size_hw: tuple[int, int] | None = None,
    ipm_hw: tuple[int, int] | None = None,
) -> dict[str, Any]:
    """Read a cached sample: exactly the arrays :func:`render_sample` gives. ``size_hw`` / ``ipm_hw``:
    the image sizes the cache's settings promise (a file of another size is an error naming it)."""
    folder = sample_dir(root, split, scene, frame)
    if not (folder / "sample.json").is_file():
        raise BimapperError(
            f"sample {split}/{scene}/{frame} is not in the cache {root} (missing {folder / 'sample.json'})"
        )
    return _read_folder(folder, size_hw, ipm_hw)


def image_sizes(cfg: Config) -> tuple[tuple[int, int], tuple[int, int] | None]:
    """(camera image size, IPM source image size or None) of ``cfg``'s rendered samples."""
    ipm = cfg.data.synthetic.ipm_size_hw
    return tuple(cfg.data.image_size_hw), (tuple(ipm) if ipm is not None else None)


def _tensors(raw: dict[str, Any]) -> dict[str, Any]:
    return {k: (torch.from_numpy(v) if isinstance(v, np.ndarray) else v) for k, v in raw.items()}


class SyntheticDataset(Dataset):
    """``split`` of the synthetic world for ``cfg``: ``scenes[split] x frames`` samples.

    Reads ``data.synthetic.cache`` when the sample is there, else renders it (identical arrays).
    Items are samples in the batch schema (torch tensors, ``meta``); use
    :func:`bimapper.data.collate` to batch them.
    """

    def __init__(self, cfg: Config, split: str) -> None:
        if split not in SPLITS:
            raise ConfigError(f"split '{split}': expected one of {', '.join(SPLITS)}")
        self.cfg, self.split = cfg, split
        self.scenes = cfg.data.synthetic.scenes[split]
        self.frames = cfg.data.synthetic.frames
        self.cache = Path(cfg.data.synthetic.cache) if cfg.data.synthetic.cache else None
        if self.cache is not None:
            check_cache(cfg, split, self.cache)

    def __len__(self) -> int:
        return self.scenes * self.frames

    def index(self, i: int) -> tuple[int, int]:
        """(scene, frame) of item ``i``."""
        if not 0 <= i < len(self):
            raise IndexError(f"synthetic {self.split}: index {i} out of range 0..{len(self) - 1}")
        return divmod(i, self.frames)

    def __getitem__(self, i: int) -> dict[str, Any]:
        scene, frame = self.index(i)
        if self.cache is not None and (sample_dir(self.cache, self.split, scene, frame) / "sample.json").is_file():
            raw = read_sample(self.cache, self.split, scene, frame, *image_sizes(self.cfg))
        else:
            raw = render_sample(self.cfg, self.split, scene, frame)
        return _tensors(raw)

    def sample_geometry(self, i: int) -> dict[str, Any]:
        """Item ``i`` without images: ``ego_pose``, ``ego_T_cam``, ``intrinsics`` and ``meta`` (what ground
        truth needs), without rendering."""
        return _tensors(sample_geometry(self.cfg, self.split, *self.index(i)))

    def rig(self, scene: int) -> Rig:
        """The (jittered) calibration of ``scene`` at the rig's native image size."""
        return scene_of(self.cfg, self.split, scene).rig
