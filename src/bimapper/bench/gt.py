"""Ground-truth throughput: BEV raster + all camera planes per sample, indexed vs scanning."""

from __future__ import annotations

import statistics
import time

import numpy as np

from bimapper.config import Config
from bimapper.engine.speed import torch_threads
from bimapper.gt.camplane import camplane_gt
from bimapper.gt.raster import rasterise
from bimapper.gt.vectors import MapVectorizer, ScanVectorizer
from bimapper.rigs import load_rig
from bimapper.synthetic.scene import make_scene
from bimapper.synthetic.town import TownConfig, generate_town

__all__ = ["time_gt"]


def _one(vec: MapVectorizer, pose: np.ndarray, ego_T_cam: np.ndarray, cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    grid = cfg.grid.build()
    index, _ = rasterise(vec.vectors(pose, grid.extent), grid, cfg.gt.line_width)
    plane, _ = camplane_gt(
        vec, pose, ego_T_cam, cfg.camplane.asl_grid(), grid, cfg.gt.line_width, cfg.gt.camplane_supersample
    )
    return index, plane


def time_gt(cfg: Config, grid_nodes: int = 12, scenes: int = 2) -> dict[str, float]:
    """Median ms per sample, on one thread, on a big synthetic town, for the indexed vectorizer and
    the scanning reference, and whether their BEV rasters and plane targets are identical."""
    with torch_threads(1):
        town = generate_town(cfg.seed, "bench", 0, TownConfig(grid_nodes=(grid_nodes, grid_nodes)))
        records = sum(len(town.map.geometries(layer)) for layer in town.map.layers)
        rig = load_rig(cfg.data.rig)
        fast, slow = MapVectorizer(town.map), ScanVectorizer(town.map)
        t_fast, t_slow, b_fast, b_slow, identical, total = [], [], [], [], 0, 0
        grid = cfg.grid.build()
        for s in range(scenes):
            sc = make_scene(town, 0, rig, cfg.seed, "bench", s)
            e = sc.rig.ego_T_cam().numpy().astype(np.float64)
            for pose in sc.poses:
                start = time.perf_counter()
                a = _one(fast, pose, e, cfg)
                t_fast.append(time.perf_counter() - start)
                start = time.perf_counter()
                b = _one(slow, pose, e, cfg)
                t_slow.append(time.perf_counter() - start)
                identical += bool(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]))
                for vec, times in ((fast, b_fast), (slow, b_slow)):  # the BEV raster alone
                    start = time.perf_counter()
                    rasterise(vec.vectors(pose, grid.extent), grid, cfg.gt.line_width)
                    times.append(time.perf_counter() - start)
                total += 1
    fast_ms, slow_ms = statistics.median(t_fast) * 1e3, statistics.median(t_slow) * 1e3
    bev_fast, bev_slow = statistics.median(b_fast) * 1e3, statistics.median(b_slow) * 1e3
    return {
        "records": records,
        "samples": total,
        "indexed_ms": fast_ms,
        "scan_ms": slow_ms,
        "speedup": slow_ms / fast_ms,
        "bev_indexed_ms": bev_fast,
        "bev_scan_ms": bev_slow,
        "bev_speedup": bev_slow / bev_fast,
        "identical": identical,
    }
