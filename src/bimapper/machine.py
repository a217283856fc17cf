"""What machine a number came from: CPU model, cores, torch version and threads, GPU if any.

CPU trainings repeat bit for bit on one machine and software stack, not across CPUs (their kernels
round differently), so result records and benchmark reports name the machine."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch


def cpu_model(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """The CPU's model name from ``/proc/cpuinfo`` (Linux), else ``'unknown'``."""
    try:
        for line in cpuinfo.read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def describe_machine() -> dict[str, Any]:
    """``{'cpu', 'cores', 'torch', 'threads', 'gpu'}``; ``gpu`` is the CUDA device name or None."""
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "gpu": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
    }
