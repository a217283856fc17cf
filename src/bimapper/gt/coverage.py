"""How much map the ground truth holds at each range: per distance band of the BEV grid (the bands
IoU is reported in), the share of cells any class marks and the share of samples with any map there.
A world whose towns end before the grid does (a wide range over small towns) shows as a far band
emptier than the near ones (``bimapper prepare-gt --coverage``; docs/synthetic.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimapper.config import Config
from bimapper.errors import ConfigError
from bimapper.gt.raster import rasterise
from bimapper.metrics.iou import bands_for

__all__ = ["BandCoverage", "band_coverage"]


@dataclass(frozen=True)
class BandCoverage:
    band_m: tuple[float, float]  # |x| range of the band's columns, metres from the ego
    cell_share: float  # mean over samples of the share of the band's cells any class marks
    sample_share: float  # share of samples with at least one marked cell in the band


def band_coverage(cfg: Config, split: str, every: int = 1) -> list[BandCoverage]:
    """The map ground truth's coverage per distance band over every ``every``-th sample of ``split``
    (BEV rasters only, from the map; nothing is rendered or cached)."""
    from bimapper.engine.datasets import gt_provider, open_dataset

    if every < 1:
        raise ConfigError(f"--coverage: expected a sample step >= 1, got {every}")
    provider = gt_provider(cfg)
    if provider is None:
        raise ConfigError(f"data.dataset: {cfg.data.dataset} brings its own labels, not map ground truth")
    ds = open_dataset(cfg, split)  # geometry only: no images are read or rendered
    grid = provider.grid
    bands = bands_for(max(abs(grid.extent[0]), abs(grid.extent[1])))  # as the IoU by band
    x = np.abs(grid.axis_centres()[0])  # (X,) column centres
    columns = [(x >= lo) & (x < hi) for lo, hi in bands]
    cells, present = np.zeros(len(bands)), np.zeros(len(bands))
    indices = range(0, len(ds), every)
    for i in indices:
        vectors = provider.vectors(ds.sample_geometry(i))
        marked = rasterise(vectors, grid, cfg.gt.line_width, provider.num_classes)[0] > 0  # (Y, X)
        for b, cols in enumerate(columns):
            cells[b] += marked[:, cols].mean()
            present[b] += marked[:, cols].any()
    n = len(indices)
    return [BandCoverage(band, cells[b] / n, present[b] / n) for b, band in enumerate(bands)]
