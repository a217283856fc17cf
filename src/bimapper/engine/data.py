"""The Lightning data module: datasets of the configured kind with ground truth attached."""

from __future__ import annotations

import lightning as L
import torch
from torch.utils.data import DataLoader, Subset

from bimapper.config import Config
from bimapper.data.augment import AugmentedDataset
from bimapper.data.batch import collate
from bimapper.engine.datasets import gt_provider, open_dataset
from bimapper.engine.sampling import EpochSampler, ShardSampler, StreamSampler
from bimapper.errors import ConfigError
from bimapper.gt.provider import WithGT

__all__ = ["BiMapperData", "augmented", "make_dataset", "scene_lengths"]


def augmented(cfg: Config, split: str) -> bool:
    """Whether ``split`` is augmented (``data.augment``; its training sampler then tags indices with the epoch)."""
    return cfg.data.augment.enabled and split in cfg.data.augment.splits


def make_dataset(cfg: Config, split: str) -> torch.utils.data.Dataset:
    """The configured dataset's ``split`` with targets attached (map ground truth, unless the dataset
    brings its own labels), augmented where ``data.augment`` says so."""
    ds, provider = open_dataset(cfg, split), gt_provider(cfg)
    if augmented(cfg, split):
        return AugmentedDataset(ds, cfg, provider)
    return ds if provider is None else WithGT(ds, provider)


class BiMapperData(L.LightningDataModule):
    """Train and validation loaders with this project's samplers (:mod:`bimapper.engine.sampling`):
    ``train.samples_per_epoch`` global samples per epoch in an order fixed by (seed, epoch), sharded
    over the ranks; the validation split sharded so that every sample is seen exactly once. The
    trainer must run with ``use_distributed_sampler=False`` (:func:`bimapper.engine.train.make_trainer`)."""

    def __init__(self, cfg: Config) -> None:
        super().__init__()
        self.cfg = cfg
        self.per_device = cfg.train.batch_size // (cfg.train.devices * cfg.train.num_nodes)

    def _rank_world(self) -> tuple[int, int]:
        trainer = getattr(self, "trainer", None)
        return (trainer.global_rank, trainer.world_size) if trainer is not None else (0, 1)

    def _loader(self, ds, sampler, generator: torch.Generator, batch_size: int | None = None) -> DataLoader:
        workers = self.cfg.train.num_workers
        return DataLoader(
            ds,
            batch_size=batch_size or self.per_device,
            sampler=sampler,
            num_workers=workers,
            collate_fn=collate,
            persistent_workers=workers > 0,
            drop_last=False,
            generator=generator,  # worker base seeds from here: the global torch RNG stays untouched
        )

    def train_dataloader(self) -> DataLoader:
        ds = make_dataset(self.cfg, "train")
        rank, world = self._rank_world()
        temporal = self.cfg.model.temporal
        if temporal.enabled or self.cfg.train.stream_order:
            lengths = scene_lengths(self.cfg, "train")
            clip = temporal.clip if temporal.enabled else 1
            sampler = StreamSampler(
                lengths,
                self.per_device,
                self.cfg.seed,
                self.cfg.train.samples_per_epoch,
                rank,
                world,
                clip=clip,
                split=temporal.seq_split,
            )
            # a clip of T frames is one batch of T x slots samples, frame-major (engine/module.py splits it)
            return self._loader(ds, sampler, sampler.generator, self.per_device * clip)
        sampler = EpochSampler(
            len(ds),
            self.cfg.train.samples_per_epoch,
            self.cfg.seed,
            rank,
            world,
            tag_epoch=augmented(self.cfg, "train"),
        )
        return self._loader(ds, sampler, sampler.generator)

    def val_dataloader(self) -> DataLoader:
        ds = make_dataset(self.cfg, "val")
        if self.cfg.train.val_samples:
            ds = Subset(ds, range(min(self.cfg.train.val_samples, len(ds))))
        rank, world = self._rank_world()
        shards = ShardSampler(len(ds), rank, world)
        # a temporal model reads the split in order, one sample per step, its state carried through
        batch = 1 if self.cfg.model.temporal.enabled else None
        return self._loader(ds, shards, torch.Generator().manual_seed(self.cfg.seed), batch)


def scene_lengths(cfg: Config, split: str) -> list[int]:
    """Frames per scene of ``split``, scenes stored one after the other (what a temporal model streams
    over): the synthetic world's fixed scenes, nuScenes' (and its export's) scenes as the devkit
    chains their samples; a ConfigError where a dataset has no sequences or augmentation is on."""
    key = "model.temporal.enabled" if cfg.model.temporal.enabled else "train.stream_order"
    if cfg.data.augment.enabled:
        raise ConfigError(f"{key}: with data.augment (per-sample draws) is not supported yet")
    if cfg.data.dataset == "synthetic":
        return [cfg.data.synthetic.frames] * cfg.data.synthetic.scenes[split]
    if cfg.data.dataset == "nuscenes":
        lengths: list[int] = []
        last = None
        for rec in open_dataset(cfg, split).records:
            scene = rec["meta"]["scene"]
            if scene != last:
                lengths.append(0)
                last = scene
            lengths[-1] += 1
        return lengths
    raise ConfigError(
        f"{key}: data.dataset '{cfg.data.dataset}' has no scene sequences (Cam2BEV's samples "
        "are single frames); use the synthetic world or nuScenes"
    )
