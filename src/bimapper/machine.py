"""What machine a number came from: CPU model, cores, a host fingerprint, software versions, GPU if any.

CPU trainings repeat bit for bit on one machine and software stack, not across CPUs (their kernels
round differently), so result records and benchmark reports name the machine."""

from __future__ import annotations

import hashlib
import os
import platform
import socket
from pathlib import Path
from typing import Any

import numpy as np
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


def _cpu_flags(cpuinfo: Path) -> str:
    try:
        for line in cpuinfo.read_text().splitlines():
            if line.lower().startswith(("flags", "features")):
                return " ".join(sorted(line.split(":", 1)[1].split()))
    except OSError:
        pass
    return ""


def host_fingerprint(cpuinfo: Path = Path("/proc/cpuinfo"), machine_id: Path = Path("/etc/machine-id")) -> str:
    """12 hex digits identifying the host: SHA-256 of its host name, ``/etc/machine-id``, CPU model and
    CPU flags (the flags decide which kernels run, so two hosts with one model name but other
    instruction sets differ). Nothing about the host can be read back from it."""
    try:
        mid = machine_id.read_text().strip()
    except OSError:
        mid = ""
    text = "\n".join([socket.gethostname(), mid, cpu_model(cpuinfo), _cpu_flags(cpuinfo)])
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def describe_machine() -> dict[str, Any]:
    """``{'cpu', 'cores', 'host', 'torch', 'numpy', 'python', 'threads', 'gpu'}``; ``host`` is
    :func:`host_fingerprint`, ``gpu`` the CUDA device name or None."""
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "host": host_fingerprint(),
        "torch": torch.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "threads": torch.get_num_threads(),
        "gpu": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
    }
