"""The engine's speed settings (``train.threads``, ``train.compile``), applied in one place by the
training engine and by ``bimapper bench train`` (docs/PERFORMANCE.md has what each one measured)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import torch

from bimapper.config import Config

__all__ = ["apply_speed_settings", "compiled_step"]

F = TypeVar("F", bound=Callable)


def apply_speed_settings(cfg: Config) -> None:
    """Set the process's intra-op thread count to ``train.threads`` (unchanged when None)."""
    if cfg.train.threads is not None and torch.get_num_threads() != cfg.train.threads:
        torch.set_num_threads(cfg.train.threads)


def compiled_step(cfg: Config, fn: F) -> F:
    """``fn`` (a training step's forward and losses) under ``torch.compile`` when ``train.compile``;
    ``dynamic=False``: a step's shapes are fixed by the config (the last short batch of an epoch
    compiles once more)."""
    if not cfg.train.compile:
        return fn
    return torch.compile(fn, dynamic=False)  # type: ignore[return-value]
