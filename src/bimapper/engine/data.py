"""The Lightning data module: datasets of the configured kind with ground truth attached."""

from __future__ import annotations

import lightning as L
import torch
from torch.utils.data import DataLoader, RandomSampler, Subset

from bimapper.config import Config
from bimapper.data.batch import collate
from bimapper.engine.datasets import gt_provider, open_dataset
from bimapper.gt.provider import WithGT

__all__ = ["BiMapperData", "make_dataset"]


def make_dataset(cfg: Config, split: str) -> torch.utils.data.Dataset:
    """The configured dataset's ``split`` with targets attached (map ground truth, unless the dataset
    brings its own labels)."""
    ds, provider = open_dataset(cfg, split), gt_provider(cfg)
    return ds if provider is None else WithGT(ds, provider)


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
