"""The ground-truth provider: computes (or reads from the cache) and attaches a sample's targets.

Targets per sample, from the sample's ``meta['map_id']``, ``ego_pose`` and ``ego_T_cam`` only:

* ``bev_gt (C, Y, X)`` uint8 one-hot and ``bev_valid (Y, X)`` (all cells: the protocol has no mask);
* ``camplane_gt (N, C, Xc, Zc)`` float32 soft coverage and ``camplane_valid (N, Xc, Zc)``;
* optionally the map vectors (``vectors()``) and the instance-id raster.

Cache: one compressed ``.npz`` per sample (BEV as a uint8 class index + int32 instance ids, planes as
float16 coverage + validity) under ``gt.cache``, keyed by a hash of everything that changes it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bimapper.config import Config
from bimapper.data.classes import get_class_set
from bimapper.errors import BatchError, ConfigError
from bimapper.files import process_alive, write_error
from bimapper.gt.camplane import camplane_gt, reference_camplane_gt
from bimapper.gt.raster import direction_raster, one_hot, rasterise
from bimapper.gt.vectors import MapVector, MapVectorizer
from bimapper.maps import MapSource

log = logging.getLogger(__name__)

__all__ = ["GTProvider", "WithGT", "GT_VERSION"]

GT_VERSION = 4  # bump when the ground-truth code changes what it produces


def _tensor(value: torch.Tensor) -> torch.Tensor:
    """A sample tensor (the batch schema's one representation); anything else is a schema error."""
    if not isinstance(value, torch.Tensor):
        raise BatchError(f"ground truth expects the sample's tensors (batch schema), got {type(value).__name__}")
    return value


def _array(value: torch.Tensor) -> np.ndarray:
    return _tensor(value).numpy()


class GTProvider:
    """Map ground truth for the config's grids, line width and class set.

    ``map_lookup`` gives the map source of a sample's ``meta['map_id']``; the dataset registry
    (:func:`bimapper.engine.datasets.dataset_spec`) supplies it, so ground truth knows no dataset.
    ``map_settings`` are the settings that change what those sources serve (e.g. how invalid nuScenes
    polygons are handled); they enter the cache key.
    """

    def __init__(
        self, cfg: Config, map_lookup: Callable[[str], MapSource], map_settings: Mapping[str, Any] | None = None
    ) -> None:
        classes = get_class_set(cfg.data.classes)
        if classes.protocol != "hdmapnet":
            raise ConfigError(
                f"data.classes: map ground truth draws the HDMapNet classes (nuscenes-map), not '{classes.name}'"
            )
        self.cfg = cfg
        self.num_classes = classes.num_classes
        self.grid = cfg.grid.build()
        self.plane = cfg.camplane.asl_grid()
        self.lookup = map_lookup
        self.map_settings = dict(map_settings or {})
        self._vectorizers: dict[str, MapVectorizer] = {}
        self.cache = Path(cfg.gt.cache) if cfg.gt.cache else None
        # the vector heads' targets (instance ids and direction bins) travel only when a model trains them
        self.vector_targets = cfg.model.vector.enabled
        self.direction_bins = cfg.model.vector.direction_bins

    def vectorizer(self, map_id: str) -> MapVectorizer:
        """The (per-map, built once) vectorizer of ``map_id``."""
        if map_id not in self._vectorizers:
            self._vectorizers[map_id] = MapVectorizer(self.lookup(map_id))
        return self._vectorizers[map_id]

    def vectors(self, sample: Mapping[str, Any]) -> list[MapVector]:
        """The sample's map vectors on the BEV grid's extent (ego frame, yaw only)."""
        return self.vectorizer(sample["meta"]["map_id"]).vectors(_array(sample["ego_pose"]), self.grid.extent)

    def key(self, sample: Mapping[str, Any]) -> str:
        """Hash of everything the sample's targets depend on."""
        g = self.cfg.gt
        parts = {
            "version": GT_VERSION,
            "map": sample["meta"]["map_id"],
            "pose": _array(sample["ego_pose"]).astype(np.float64).tobytes().hex(),
            "calib": _array(sample["ego_T_cam"]).astype(np.float64).tobytes().hex(),
            "grid": self.grid.to_dict(),
            "plane": self.plane.to_dict(),
            "supersample": g.camplane_supersample,
            "line_width": g.line_width,
            "asl_gt": g.asl_gt,
            "classes": self.cfg.data.classes,
        }
        if self.map_settings:  # absent for sources without settings, so their keys stay as they were
            parts["map_settings"] = self.map_settings
        return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()

    def compute(self, sample: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """Targets of one sample, computed: ``bev_index``, ``instances``, ``camplane``, ``camplane_valid``
        and, with the vector heads on, ``direction`` (:func:`bimapper.gt.raster.direction_raster`)."""
        pose = _array(sample["ego_pose"]).astype(np.float64)
        ego_T_cam = _tensor(sample["ego_T_cam"]).to(torch.float64)
        mv = self.vectorizer(sample["meta"]["map_id"])
        vectors = mv.vectors(pose, self.grid.extent)
        index, instances = rasterise(vectors, self.grid, self.cfg.gt.line_width, self.num_classes)
        extra = {}
        if self.vector_targets:
            extra["direction"] = direction_raster(
                vectors, self.grid, index, self.cfg.gt.line_width, self.direction_bins
            )
            extra["direction_bins"] = np.int32(self.direction_bins)
        if self.cfg.gt.asl_gt == "reference":
            plane, valid = reference_camplane_gt(one_hot(index, self.num_classes), ego_T_cam, self.plane, self.grid)
        else:
            plane, valid = camplane_gt(
                mv,
                pose,
                ego_T_cam,
                self.plane,
                self.grid,
                self.cfg.gt.line_width,
                self.cfg.gt.camplane_supersample,
                self.num_classes,
            )
        return {"bev_index": index, "instances": instances, "camplane": plane, "camplane_valid": valid, **extra}

    def path(self, key: str) -> Path:
        assert self.cache is not None
        return self.cache / key[:2] / f"{key}.npz"

    def targets(self, sample: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """Targets from the cache when present (else computed, and stored when a cache is set)."""
        if self.cache is None:
            return self.compute(sample)
        path = self.path(self.key(sample))
        cached = self.read(path) if path.is_file() else None
        if cached is not None and self._direction_ok(cached):
            return cached
        out = self.compute(sample)
        self.store(path, out)
        out["camplane"] = out["camplane"].astype(np.float16).astype(np.float32)  # exactly what a reload gives
        return out

    def _direction_ok(self, targets: Mapping[str, np.ndarray]) -> bool:
        """Whether cached targets serve this provider: with the vector heads on, the entry needs its
        direction raster at this bin count (an entry written without one is computed again)."""
        if not self.vector_targets:
            return True
        return "direction" in targets and int(targets.get("direction_bins", -1)) == self.direction_bins

    def prepare(self, sample: Mapping[str, Any]) -> bool:
        """Compute and store the sample's targets unless the cache has them; True when computed."""
        path = self.path(self.key(sample))
        if path.is_file() and (cached := self.read(path)) is not None and self._direction_ok(cached):
            return False
        self.store(path, self.compute(sample))
        return True

    @staticmethod
    def read(path: Path) -> dict[str, np.ndarray] | None:
        """A cache entry's targets, or None (with a warning naming the file) when it cannot be read: the
        entry is then computed again and replaced, since a cache entry is a function of its key."""
        try:
            with np.load(path) as f:
                out = {
                    "bev_index": f["bev_index"],
                    "instances": f["instances"],
                    "camplane": f["camplane"].astype(np.float32),
                    "camplane_valid": f["camplane_valid"],
                }
                if "direction" in f.files:
                    out["direction"], out["direction_bins"] = f["direction"], f["direction_bins"]
                return out
        except Exception as exc:  # truncated, not a zip, a missing array, unreadable
            log.warning("GT cache entry %s is unreadable (%s: %s); computing it again", path, type(exc).__name__, exc)
            return None

    def remove_stale_temp_files(self) -> list[Path]:
        """Delete the temp files (``.<key>.npz.<pid>.tmp.npz``) of writers that died (their process is gone)."""
        if self.cache is None or not self.cache.is_dir():
            return []
        stale = []
        for tmp in self.cache.glob("*/.*.tmp.npz"):
            pid = tmp.name.split(".")[-3]
            if not pid.isdigit() or not process_alive(int(pid)):
                tmp.unlink(missing_ok=True)
                stale.append(tmp)
        return stale

    @staticmethod
    def store(path: Path, out: Mapping[str, np.ndarray]) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npz")
        extra = {k: out[k] for k in ("direction", "direction_bins") if k in out}
        try:
            np.savez_compressed(
                tmp,
                bev_index=out["bev_index"],
                instances=out["instances"],
                camplane=out["camplane"].astype(np.float16),
                camplane_valid=out["camplane_valid"],
                **extra,
            )
            os.replace(tmp, path)
        except OSError as exc:  # a full disk: one line naming the folder, no temp file left
            raise write_error(exc, path, "ground-truth cache entry") from None
        finally:
            tmp.unlink(missing_ok=True)

    def attach(self, sample: dict[str, Any], use_cache: bool = True) -> dict[str, Any]:
        """The sample with ``bev_gt``, ``bev_valid``, ``camplane_gt``, ``camplane_valid`` added (tensors);
        ``use_cache=False`` computes them without reading or writing the cache (augmented samples)."""
        t = self.targets(sample) if use_cache else self.compute(sample)
        out = dict(sample)
        out["bev_gt"] = torch.from_numpy(one_hot(t["bev_index"], self.num_classes))
        out["bev_valid"] = torch.ones(self.grid.shape, dtype=torch.bool)
        out["camplane_gt"] = torch.from_numpy(np.ascontiguousarray(t["camplane"], dtype=np.float32))
        out["camplane_valid"] = torch.from_numpy(np.ascontiguousarray(t["camplane_valid"]))
        if self.vector_targets:
            out["bev_instance"] = torch.from_numpy(np.ascontiguousarray(t["instances"], dtype=np.int32))
            out["bev_direction"] = torch.from_numpy(np.ascontiguousarray(t["direction"], dtype=np.uint8))
        return out


class WithGT(torch.utils.data.Dataset):
    """A dataset whose samples get their targets attached by a :class:`GTProvider`."""

    def __init__(self, dataset: torch.utils.data.Dataset, provider: GTProvider) -> None:
        self.dataset, self.provider = dataset, provider

    def __len__(self) -> int:
        return len(self.dataset)  # type: ignore[arg-type]

    def __getitem__(self, i: int) -> dict[str, Any]:
        return self.provider.attach(self.dataset[i])
