"""Data-loading throughput: ground-truth cache preparation per sample, and samples per second of the
configured dataset with cached targets through a DataLoader (figures for docs/PERFORMANCE.md)."""

from __future__ import annotations

import shutil
import statistics
import tempfile
import time

from torch.utils.data import DataLoader

from bimapper.config import Config, with_overrides
from bimapper.data.batch import collate
from bimapper.engine.datasets import gt_provider, open_dataset
from bimapper.errors import ConfigError
from bimapper.gt.provider import WithGT

__all__ = ["time_loader"]


def time_loader(cfg: Config, split: str = "train", workers: int = 2, batch_size: int = 4, epochs: int = 5) -> dict:
    """Prepare the split's GT cache in a fresh folder (median seconds per sample, one process), then
    read the split ``epochs`` times through a DataLoader with ``workers`` (samples/s after the first batch)."""
    cache = tempfile.mkdtemp(prefix="bimapper-bench-gt-")
    try:
        cfg = with_overrides(cfg, [f"gt.cache={cache}"])
        ds, provider = open_dataset(cfg, split), gt_provider(cfg)
        if provider is None:
            raise ConfigError(
                f"data.dataset: '{cfg.data.dataset}' brings its own labels; there is no ground truth to time"
            )
        prep = []
        for i in range(len(ds)):
            start = time.perf_counter()
            sample = ds.sample_geometry(i)
            provider.prepare(sample)
            prep.append(time.perf_counter() - start)
        loader = DataLoader(
            WithGT(ds, provider),
            batch_size=batch_size,
            shuffle=True,
            num_workers=workers,
            collate_fn=collate,
            persistent_workers=workers > 0,
        )
        count, start = 0, None
        for _ in range(epochs):
            for batch in loader:
                if start is None:  # the first batch pays for the worker start-up
                    start = time.perf_counter()
                    continue
                count += batch["images"].shape[0]
        elapsed = time.perf_counter() - start
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    return {
        "dataset": cfg.data.dataset,
        "samples": len(ds),
        "image_size_hw": list(cfg.data.image_size_hw),
        "cameras": int(sample["ego_T_cam"].shape[0]),
        "workers": workers,
        "batch_size": batch_size,
        "gt_prepare_s": statistics.median(prep),
        "samples_per_s": count / elapsed,
        "timed_samples": count,
    }
