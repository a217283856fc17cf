"""Samplers whose order is a pure function of (seed, epoch, rank), so a resumed or distributed run
sees exactly what an uninterrupted single run would.

Lightning's own distributed-sampler replacement is switched off (``use_distributed_sampler=False``):
it would swap the training sampler for a ``DistributedSampler`` over the whole split, dropping
``train.samples_per_epoch``, and pad the validation split with repeated samples.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import torch
from torch.utils.data import Sampler

__all__ = ["EpochSampler", "ShardSampler", "StreamSampler", "mix_seed"]


def mix_seed(seed: int, epoch: int) -> int:
    """A 63-bit seed for the pair ``(seed, epoch)`` (a splitmix64 finaliser: distinct pairs give
    unrelated streams, no state)."""
    z = (seed * 0x9E3779B97F4A7C15 + epoch * 0xBF58476D1CE4E5B9 + 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    return (z ^ (z >> 31)) & 0x7FFFFFFFFFFFFFFF


class _Seeded(Sampler[int]):
    """An order that is a function of ``(seed, epoch)``; ``generator`` (for the DataLoader's worker
    seeds) is re-seeded with the epoch too."""

    seed: int

    def _start(self) -> None:
        self.epoch = 0
        self.generator = torch.Generator()
        self.set_epoch(0)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch
        self.generator.manual_seed(mix_seed(self.seed, 2 * epoch + 1))


class EpochSampler(_Seeded):
    """Training order: epoch ``e`` draws ``num_samples`` of ``size`` indices without replacement from a
    permutation seeded by ``(seed, e)``; rank ``r`` of ``world`` takes every ``world``-th of them
    (the list is padded by wrapping around so every rank gets the same count, as DDP needs).

    ``generator`` is re-seeded in :meth:`set_epoch` too; give it to the DataLoader so the worker
    base seeds it draws are a function of the epoch and the global torch RNG is never touched.
    ``tag_epoch``: yield ``epoch * size + i`` instead of ``i`` (for :class:`bimapper.data.augment.AugmentedDataset`,
    whose draws are a function of the epoch and the index).
    """

    def __init__(
        self, size: int, num_samples: int | None, seed: int, rank: int = 0, world: int = 1, tag_epoch: bool = False
    ) -> None:
        if size < 1:
            raise ValueError("EpochSampler: the split is empty")
        self.size, self.seed, self.rank, self.world = size, seed, rank, world
        self.tag_epoch = tag_epoch
        self.num_samples = min(num_samples, size) if num_samples else size
        self.per_rank = -(-self.num_samples // world)
        self._start()

    def epoch_indices(self, epoch: int) -> list[int]:
        """Every rank's indices of ``epoch`` together, in draw order (before sharding)."""
        g = torch.Generator().manual_seed(mix_seed(self.seed, 2 * epoch))
        order = torch.randperm(self.size, generator=g)[: self.num_samples].tolist()
        total = self.per_rank * self.world
        return (order * (total // len(order) + 1))[:total]

    def __iter__(self) -> Iterator[int]:
        offset = self.epoch * self.size if self.tag_epoch else 0
        return iter([offset + i for i in self.epoch_indices(self.epoch)[self.rank :: self.world]])

    def __len__(self) -> int:
        return self.per_rank


class ShardSampler(Sampler[int]):
    """Evaluation order: indices ``rank, rank + world, ...`` of ``size``: every sample exactly once over
    all ranks (no padding, so ranks may differ by one sample)."""

    def __init__(self, size: int, rank: int = 0, world: int = 1) -> None:
        self.size, self.rank, self.world = size, rank, world

    def __iter__(self) -> Iterator[int]:
        return iter(range(self.rank, self.size, self.world))

    def __len__(self) -> int:
        return len(range(self.rank, self.size, self.world))


class StreamSampler(_Seeded):
    """Streaming order for a temporal model (StreamMapNet's): every batch holds ``slots`` samples, and
    slot ``b`` of consecutive batches walks one scene frame by frame, then the next scene given to
    that slot. The split is scenes of ``lengths[k]`` frames stored one after the other (scene ``k``'s
    frame ``f`` at index ``sum(lengths[:k]) + f``).

    Training (``shuffle``): the scenes are permuted by ``(seed, epoch)`` and dealt to the slots of all
    ranks (rank ``r`` takes slots ``r * slots ...``), each slot's walk cut to the shortest so batches
    stay aligned, and to ``num_samples`` in all (rounded down to whole batches). Evaluation (no
    shuffle): the scenes in order, dealt the same way; with one slot every sample is seen once in
    order. With ``clip`` T > 1 every walk is cut to whole multiples of T, so T consecutive batches of
    ``slots`` form one training clip (:func:`bimapper.engine.module.clip_forward`).

    ``split`` S > 1 (training): each scene is first cut into S sub-sequences of near-equal length
    (the longer ones first), and the sub-sequences are what is permuted and dealt, so a stretch of
    batches mixes more scenes (the ``seq_split_num`` of StreamPETR-style group samplers). A model
    restarts its state at each one, since its first frame does not follow the slot's previous frame
    (unless the slot's previous run is the part of the same scene just before it: then the two are
    one longer stretch of road, as they were driven).
    """

    def __init__(
        self,
        lengths: list[int],
        slots: int,
        seed: int = 0,
        num_samples: int | None = None,
        rank: int = 0,
        world: int = 1,
        shuffle: bool = True,
        clip: int = 1,
        split: int = 1,
    ) -> None:
        if split < 1:
            raise ValueError(f"StreamSampler: split must be at least 1, got {split}")
        starts = [0]
        for n in lengths[:-1]:
            starts.append(starts[-1] + n)
        self.scene_indices = [list(range(a, a + n)) for a, n in zip(starts, lengths, strict=True)]
        if shuffle and split > 1:
            self.scene_indices = [part for scene in self.scene_indices for part in _cut(scene, split)]
        if len(self.scene_indices) < slots * world:
            what = "scenes" if split == 1 else f"sub-sequences (scenes cut in {split})"
            raise ValueError(
                f"StreamSampler: {len(self.scene_indices)} {what} for {slots * world} batch slots; each slot needs one"
            )
        self.slots, self.seed, self.num_samples = slots, seed, num_samples
        self.rank, self.world, self.shuffle, self.clip = rank, world, shuffle, clip
        self._start()

    def _walks(self) -> list[list[int]]:
        order = list(range(len(self.scene_indices)))
        if self.shuffle:
            g = torch.Generator().manual_seed(mix_seed(self.seed, 2 * self.epoch))
            order = torch.randperm(len(order), generator=g).tolist()
        lanes = self.slots * self.world
        walks = [[i for s in order[k::lanes] for i in self.scene_indices[s]] for k in range(lanes)]
        steps = min(len(w) for w in walks)
        if self.num_samples:
            steps = min(steps, max(self.num_samples // lanes, 1))
        if self.clip > 1:  # whole clips only (a training batch is ``clip`` consecutive streaming batches)
            if steps < self.clip:
                raise ValueError(f"StreamSampler: walks of {steps} frames are shorter than a clip of {self.clip}")
            steps -= steps % self.clip
        return [w[:steps] for w in walks[self.rank * self.slots : (self.rank + 1) * self.slots]]

    def __iter__(self) -> Iterator[int]:
        walks = self._walks()
        return iter([w[t] for t in range(len(walks[0])) for w in walks])

    def __len__(self) -> int:
        return len(self._walks()[0]) * self.slots


def _cut(frames: list[int], parts: int) -> list[list[int]]:
    """``frames`` in ``min(parts, len)`` consecutive runs of near-equal length, the longer ones first."""
    return [run.tolist() for run in np.array_split(np.asarray(frames), min(parts, len(frames)))]
