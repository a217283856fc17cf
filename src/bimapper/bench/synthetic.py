"""Rendering throughput of the synthetic world (samples per second on one core)."""

from __future__ import annotations

import statistics
import time

import cv2

from bimapper.config import Config
from bimapper.synthetic.dataset import render_sample

__all__ = ["time_synthetic"]


def time_synthetic(cfg: Config, samples: int = 10, warmup: int = 1) -> dict[str, float]:
    """Median and mean seconds per sample for ``samples`` consecutive frames of train scenes 1+ (after
    ``warmup`` frames of scene 0), on one core. The mean includes the ground-texture rebuilds (every
    frame or two), so its rate is the throughput of rendering a cache."""
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        frames = cfg.data.synthetic.frames
        for i in range(warmup):
            render_sample(cfg, "train", 0, i % frames)
        times = []
        for i in range(samples):
            start = time.perf_counter()
            render_sample(cfg, "train", i // frames + 1, i % frames)
            times.append(time.perf_counter() - start)
    finally:
        cv2.setNumThreads(threads)
    median, mean = statistics.median(times), statistics.fmean(times)
    return {"sample_s": median, "samples_per_s": 1.0 / median, "mean_sample_s": mean, "mean_samples_per_s": 1.0 / mean}
