"""The Lightning data module: datasets of the configured kind with ground truth attached."""

from __future__ import annotations

import lightning as L
import torch
from torch.utils.data import DataLoader, RandomSampler, Subset

from bimapper.config import Config
from bimapper.data.batch import collate
from bimapper.errors import ConfigError
from bimapper.gt.provider import GTProvider, WithGT

__all__ = ["BiMapperData", "base_dataset", "make_dataset"]


def base_dataset(cfg: Config, split: str) -> torch.utils.data.Dataset:
    """The configured dataset's ``split`` without targets (items in the batch schema; each dataset
    also offers ``sample_geometry(i)``: the item without images)."""
    if cfg.data.dataset == "synthetic":
        from bimapper.synthetic.dataset import SyntheticDataset

        return SyntheticDataset(cfg, split)
    if cfg.data.dataset == "nuscenes":
        from bimapper.nuscenes.dataset import NuScenesDataset

        return NuScenesDataset(cfg, split)
    if cfg.data.dataset == "cam2bev":
        from bimapper.cam2bev.dataset import Cam2BEVDataset

        return Cam2BEVDataset(cfg, split)
    raise ConfigError(f"data.dataset: unknown dataset '{cfg.data.dataset}' (synthetic, nuscenes, cam2bev)")


def make_dataset(cfg: Config, split: str) -> torch.utils.data.Dataset:
    """The configured dataset's ``split`` with targets attached (map ground truth, unless the dataset
    brings its own labels)."""
    ds = base_dataset(cfg, split)
    return ds if getattr(ds, "provides_targets", False) else WithGT(ds, GTProvider(cfg))


class BiMapperData(L.LightningDataModule):
    def __init__(self, cfg: Config) -> None:
        super().__init__()
        self.cfg = cfg
        self.per_device = cfg.train.batch_size // (cfg.train.devices * cfg.train.num_nodes)

    def _loader(self, ds, sampler=None, shuffle: bool = False) -> DataLoader:
        workers = self.cfg.train.num_workers
        return DataLoader(
            ds,
            batch_size=self.per_device,
            sampler=sampler,
            shuffle=shuffle if sampler is None else None,
            num_workers=workers,
            collate_fn=collate,
            persistent_workers=workers > 0,
            drop_last=False,
        )

    def train_dataloader(self) -> DataLoader:
        ds = make_dataset(self.cfg, "train")
        n = self.cfg.train.samples_per_epoch
        gen = torch.Generator().manual_seed(self.cfg.seed)
        sampler = RandomSampler(ds, replacement=False, num_samples=min(n, len(ds)) if n else None, generator=gen)
        return self._loader(ds, sampler)

    def val_dataloader(self) -> DataLoader:
        ds = make_dataset(self.cfg, "val")
        if self.cfg.train.val_samples:
            ds = Subset(ds, range(min(self.cfg.train.val_samples, len(ds))))
        return self._loader(ds)
