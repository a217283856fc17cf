"""The engine's speed settings (``train.threads``, ``train.compile``), applied in one place by the
training engine and by ``bimapper bench train`` (docs/PERFORMANCE.md has what each one measured)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TypeVar

import torch

from bimapper.config import Config

__all__ = [
    "DEMO_PRECISIONS",
    "apply_speed_settings",
    "compiled_step",
    "demo_precision",
    "native_bf16_cpu",
    "torch_threads",
]

DEMO_PRECISIONS = ("auto", "fp32", "bf16")

F = TypeVar("F", bound=Callable)


@contextmanager
def torch_threads(threads: int | None) -> Iterator[None]:
    """The process's intra-op thread count set to ``threads`` inside the block (unchanged when None)
    and restored after it, so a benchmark called as a library leaves the caller's setting alone."""
    before = torch.get_num_threads()
    if threads is not None and threads != before:
        torch.set_num_threads(threads)
    try:
        yield
    finally:
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)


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


def native_bf16_cpu() -> bool:
    """Whether this CPU computes bf16 natively (AVX512-BF16 or AMX), so oneDNN's bf16 convolutions are
    fast; elsewhere bf16 is emulated and slower than fp32."""
    cpu = getattr(torch, "cpu", None)
    checks = [getattr(cpu, name, None) for name in ("_is_avx512_bf16_supported", "_is_amx_tile_supported")]
    return any(check() for check in checks if check is not None)


def demo_precision(choice: str) -> list[str]:
    """The overrides that give ``bimapper demo --precision choice``: ``fp32``; ``bf16`` (bf16 autocast,
    ``train.precision=bf16-mixed``); ``auto``: bf16 on a GPU (the engine's default there) and on a CPU
    with native bf16, else fp32."""
    if choice not in DEMO_PRECISIONS:
        raise ValueError(f"--precision: '{choice}' is not one of {', '.join(DEMO_PRECISIONS)}")
    if choice == "bf16" or (choice == "auto" and not torch.cuda.is_available() and native_bf16_cpu()):
        return ["train.precision=bf16-mixed"]
    if choice == "fp32":
        return ["train.precision=32-true"]
    return []
