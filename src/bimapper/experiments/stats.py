"""The verdict rule of the result tables: a paired t-interval over seeds against the machine floor.

Each seed renders another world, so two variants are compared by their difference on the same seed
(``d_k = mIoU(row, seed k) - mIoU(reference, seed k)``). Over the ``n`` seeds both have:

* the two-sided Student-t interval of the mean difference at ``LEVEL`` (95 %):
  ``mean ± t(1 - (1 - LEVEL) / 2, n - 1) * s / sqrt(n)`` with ``s`` the sample standard deviation
  (``ddof = 1``);
* ``MACHINE_FLOOR``: the largest difference measured between two machines for one configuration and
  seed: the demo recipe's Bi-Mapper read 29.2 / 21.9 / 23.9 mIoU on seeds 0 / 1 / 2 on the
  2026-12-17 machine (results/table1) and 30.0 / 21.8 / 26.1 on the 2026-12-19 machine
  (results/cpu-precision, fp32), and 31.0 on seed 0 on the 2026-12-16 machine: the largest gap is
  2.2 points (seed 2). A difference inside it can come from the machine alone.

The verdict (docs/RESULTS.md, "How a verdict is read"): **ahead** / **behind** when the whole interval
lies beyond the floor on one side; **same** when the whole interval lies inside the floor; otherwise
**open**: the interval touches the floor, and the claim gets ``SEEDS_WHEN_OPEN`` seeds (then, still
touching, it stays open and the table says so). One pair has no interval: **one seed**.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass

from scipy import stats

__all__ = ["LEVEL", "MACHINE_FLOOR", "SEEDS_WHEN_OPEN", "PairedVerdict", "paired_verdict"]

LEVEL = 0.95
MACHINE_FLOOR = 0.022  # mIoU as a fraction (2.2 points)
SEEDS_WHEN_OPEN = 5


@dataclass(frozen=True)
class PairedVerdict:
    """A paired difference over ``n`` seeds: mean, its t-interval ``[low, high]`` (None for n < 2) and
    the verdict word (fractions of mIoU, like the records)."""

    n: int
    mean: float
    low: float | None
    high: float | None
    verdict: str

    def cell(self, scale: float = 100.0) -> str:
        """``+1.2 [-0.3, +2.7] open`` in points (the interval omitted for one seed)."""
        if self.low is None or self.high is None:
            return f"{_signed(self.mean * scale)} {self.verdict}"
        low, high = _signed(self.low * scale), _signed(self.high * scale)
        return f"{_signed(self.mean * scale)} [{low}, {high}] {self.verdict}"


def _signed(value: float) -> str:
    text = f"{value:+.1f}"
    return "0.0" if text in ("+0.0", "-0.0") else text


def paired_verdict(diffs: list[float], floor: float = MACHINE_FLOOR, level: float = LEVEL) -> PairedVerdict:
    """The verdict of the module docstring for the per-seed differences ``diffs`` (fractions of mIoU)."""
    if not diffs:
        raise ValueError("paired_verdict: no paired differences")
    n, mean = len(diffs), statistics.fmean(diffs)
    if n < 2:
        return PairedVerdict(n, mean, None, None, "one seed")
    half = stats.t.ppf(1 - (1 - level) / 2, n - 1) * statistics.stdev(diffs) / math.sqrt(n)
    low, high = mean - half, mean + half
    if low > floor:
        word = "ahead"
    elif high < -floor:
        word = "behind"
    elif -floor < low and high < floor:
        word = "same"
    else:
        word = "open" if n >= SEEDS_WHEN_OPEN else f"open: {SEEDS_WHEN_OPEN} seeds"
    return PairedVerdict(n, mean, float(low), float(high), word)
