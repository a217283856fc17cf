"""What a training run folder holds, and writing it so that no run is lost or mixed with another.

* :func:`prepare_run_folder`: a run folder that already holds a run is refused unless the run is
  resumed from a checkpoint inside it, or ``force`` clears that run's files first; stale temp files
  of killed writes are removed; on resume the metric history is cut back to the checkpoint's epoch.
* :class:`AtomicCheckpointIO`: checkpoints written to a temp file in the destination folder, synced
  and renamed over the old one (a kill leaves the old file or the new one, never a partial file);
  every load passes ``weights_only=True`` (no code runs from a checkpoint, whatever
  ``TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD`` says).
* :class:`RunCSVLogger`: Lightning's CSV logger without its delete-on-start, so ``csv/metrics.csv``
  keeps the whole history across resumes.
"""

from __future__ import annotations

import copy
import csv
import errno
import json
import os
import shutil
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import torch
from lightning.fabric.loggers.logger import rank_zero_experiment
from lightning.pytorch.loggers import CSVLogger
from lightning.pytorch.loggers.csv_logs import ExperimentWriter
from lightning.pytorch.plugins.io import TorchCheckpointIO

from bimapper.config import RESOLVED_CONFIG_NAME, Config
from bimapper.config.typed import to_data
from bimapper.engine.module import CHECKPOINT_KEY, read_checkpoint
from bimapper.errors import BimapperError
from bimapper.files import process_alive, short, write_error

__all__ = [
    "AtomicCheckpointIO",
    "RESUME_KEYS",
    "RUN_ENTRIES",
    "RunCSVLogger",
    "RunFolderError",
    "check_resume",
    "lock_holder",
    "prepare_run_folder",
    "run_lock",
]

RUN_ENTRIES = (RESOLVED_CONFIG_NAME, "checkpoints", "csv", "tensorboard")
"""What :func:`bimapper.engine.train` writes into a run folder (``force`` removes exactly these)."""

TMP_MARK = ".tmp"  # in every temp file name the package writes next to its destination


class RunFolderError(BimapperError, ValueError):
    """A run folder cannot be used as asked (the message names it and the way out)."""


def _metrics_csv(run_dir: Path) -> Path:
    return run_dir / "csv" / "metrics.csv"


def _is_inside(path: Path, folder: Path) -> bool:
    return folder.resolve() in path.resolve().parents


def remove_stale_temp_files(folder: Path) -> list[Path]:
    """Delete the temp files (``.<name>.*tmp*``) a killed write left in ``folder``; returns them."""
    stale = [p for p in folder.glob(".*") if p.is_file() and TMP_MARK in p.name] if folder.is_dir() else []
    for path in stale:
        path.unlink(missing_ok=True)
    return stale


def _trim_metrics(path: Path, epoch: int) -> None:
    """Keep the rows of epochs up to ``epoch`` (the checkpoint's); rows of the epoch a kill cut short
    are logged again by the resumed run. Rows without an epoch (the LR monitor's) are kept up to the
    last kept step."""
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        fields, rows = reader.fieldnames or [], list(reader)

    def number(row: dict, key: str) -> int | None:
        return int(float(row[key])) if row.get(key) else None

    in_epochs = [r for r in rows if number(r, "epoch") is not None and number(r, "epoch") <= epoch]
    last_step = max((number(r, "step") or 0 for r in in_epochs), default=-1)
    kept = [r for r in rows if r in in_epochs or (number(r, "epoch") is None and (number(r, "step") or 0) <= last_step)]
    tmp = path.with_name(f".{path.name}{TMP_MARK}")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(kept)
    os.replace(tmp, path)


RESUME_KEYS = ("model", "train.lr", "train.weight_decay", "train.milestones", "train.gamma", "seed", "data", "gt")
"""What a resumed run must share with its checkpoint: what it takes from the checkpoint whatever the
config says (the weights' shapes, the optimiser's and the LR schedule's state), and what decides the
samples it trains on (the seed: the synthetic world and the sample order; every data and ground-truth
setting). A config that differs there is refused, naming both values. Where the caches live is free."""

_FREE_ON_RESUME = (
    ("model", "encoder", "pretrained"),
    ("model", "encoder", "weights_path"),
    ("data", "synthetic", "cache"),
    ("gt", "cache"),
)
"""Settings a resume may change: where the initial trunk weights came from (they are in the
checkpoint now) and where the caches are (each cache checks its own settings on use)."""


def get_dotted(data: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        data = data.get(part) if isinstance(data, dict) else None
    return data


def first_difference(a: Any, b: Any, key: str) -> tuple[str, Any, Any] | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            found = first_difference(a.get(k), b.get(k), f"{key}.{k}")
            if found:
                return found
        return None
    same = a == b or (isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)) and list(a) == list(b))
    return None if same else (key, a, b)


def check_resume(cfg: Config, resume: str | Path) -> dict[str, Any]:
    """Read the checkpoint to resume from (weights-only; errors name the file) and refuse a config
    whose :data:`RESUME_KEYS` differ from the checkpoint's (both values named). Returns the checkpoint."""
    ckpt = read_checkpoint(resume)
    stored, now = copy.deepcopy(ckpt[CHECKPOINT_KEY]["config"]), to_data(cfg)
    for data in (stored, now):
        for *parents, leaf in _FREE_ON_RESUME:
            section = get_dotted(data, ".".join(parents))
            if isinstance(section, dict):
                section.pop(leaf, None)
    for key in RESUME_KEYS:
        found = first_difference(get_dotted(stored, key), get_dotted(now, key), key)
        if found:
            name, old, new = found
            why = (
                "keeps the checkpoint's weights, optimiser and LR schedule"
                if key.startswith(("model", "train"))
                else "continues the checkpoint's epochs on its samples (seed, data and ground truth)"
            )
            raise RunFolderError(
                f"--resume {resume}: {name} is {short(old)} in the checkpoint but {short(new)} in the config; "
                f"a resumed run {why}, so resume with the checkpoint's value (its config.yaml) or start a new run"
            )
    return ckpt


def has_checkpoint(run_dir: Path) -> bool:
    """Whether ``run_dir/checkpoints`` holds a checkpoint (a folder without one holds no run)."""
    folder = run_dir / "checkpoints"
    return folder.is_dir() and any(p.is_file() for p in folder.glob("*.ckpt"))


def prepare_run_folder(
    run_dir: Path, resume: str | Path | None = None, force: bool = False, resume_epoch: int | None = None
) -> None:
    """Make ``run_dir`` ready for a run (see the module docstring); raises :class:`RunFolderError`.
    ``resume_epoch``: the resume checkpoint's epoch, to which ``csv/metrics.csv`` is cut back."""
    if run_dir.exists() and not run_dir.is_dir():
        raise RunFolderError(f"--out {run_dir} is a file, not a folder; choose a folder for the run")
    existing = [name for name in RUN_ENTRIES if (run_dir / name).exists()]
    resuming_here = resume is not None and _is_inside(Path(resume), run_dir)
    if existing and not resuming_here:
        # a folder without a checkpoint holds no run: what a start that failed before its first one left
        # (config.yaml, empty logs) is cleared as --force would
        if not force and has_checkpoint(run_dir):
            how = f"resume it with --resume {run_dir / 'checkpoints' / 'last.ckpt'}, " if resume is None else ""
            raise RunFolderError(
                f"run folder {run_dir} already holds a run ({', '.join(existing)}); {how}choose another --out, "
                "or pass --force to delete that run's files first"
            )
        for name in existing:
            target = run_dir / name
            shutil.rmtree(target) if target.is_dir() else target.unlink()
    remove_stale_temp_files(run_dir / "checkpoints")
    if resuming_here and resume_epoch is not None and _metrics_csv(run_dir).is_file():
        _trim_metrics(_metrics_csv(run_dir), int(resume_epoch))


def _first_line(exc: BaseException) -> str:
    lines = [line for line in str(exc).splitlines() if "No space" in line] or str(exc).splitlines() or [""]
    return lines[0][:200]


class AtomicCheckpointIO(TorchCheckpointIO):
    """Checkpoints through a temp file in the destination folder + ``os.replace``; loads weights-only."""

    def save_checkpoint(self, checkpoint: dict[str, Any], path: str | Path, storage_options: Any = None) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}{TMP_MARK}")
        try:
            with tmp.open("wb") as f:
                torch.save(checkpoint, f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except OSError as exc:  # a full disk: one line naming the folder and its free space
            raise write_error(exc, path, "checkpoint") from None
        except RuntimeError as exc:  # torch's zip writer reports a failed write as a RuntimeError
            text = str(exc)
            if "No space left" not in text and "write" not in text.lower():
                raise
            code = errno.ENOSPC if "No space" in text else errno.EIO
            raise write_error(OSError(code, _first_line(exc)), path, "checkpoint") from None
        finally:
            tmp.unlink(missing_ok=True)

    def load_checkpoint(self, path: str | Path, map_location: Any = None, weights_only: bool | None = None) -> dict:
        return read_checkpoint(path, map_location or "cpu")  # weights_only=True, errors naming the file


class _AppendingWriter(ExperimentWriter):
    """Lightning's CSV writer, appending to an existing ``metrics.csv`` under its header."""

    def _check_log_dir_exists(self) -> None:  # Lightning's deletes metrics.csv here
        if os.path.isfile(self.metrics_file_path):
            with open(self.metrics_file_path, newline="") as f:
                self.metrics_keys = sorted(csv.DictReader(f).fieldnames or [])


class RunCSVLogger(CSVLogger):
    """:class:`CSVLogger` whose ``metrics.csv`` survives a resume (rows are appended)."""

    @property
    @rank_zero_experiment
    def experiment(self) -> ExperimentWriter:
        if self._experiment is None:
            self._fs.makedirs(self.root_dir, exist_ok=True)
            self._experiment = _AppendingWriter(log_dir=self.log_dir)
        return self._experiment


def _lock_path(run_dir: Path) -> Path:
    return run_dir.with_name(run_dir.name + ".lock")


def lock_holder(run_dir: Path) -> dict[str, Any] | None:
    """The live process (pid, host, started) holding ``run_dir``'s lock, or None when none does (no lock,
    an unreadable one, or one whose process on this host is gone)."""
    try:
        holder = json.loads(_lock_path(run_dir).read_text())
    except (OSError, ValueError):
        return None
    pid = holder.get("pid") if isinstance(holder, dict) else None
    if not isinstance(pid, int):
        return None
    return holder if holder.get("host") != socket.gethostname() or process_alive(pid) else None


_HELD: set[Path] = set()  # the run folders whose lock this process holds


@contextmanager
def run_lock(run_dir: Path, reentrant: bool = False) -> Iterator[None]:
    """Hold ``<run_dir>.lock`` (pid, host, start time; created with ``O_EXCL``, so of two processes
    that start at the same moment exactly one gets it) while a run trains or is scored: a second
    process on the same folder (``bimapper train --out`` from another shell, another experiment
    runner sharing the run) stops with the holder's pid instead of writing the same checkpoints. A
    lock left by a process that died is taken over. ``reentrant``: a lock this process already holds
    is fine (the experiment runner holds it around :func:`~bimapper.engine.train`)."""
    run_dir = Path(run_dir).absolute()
    if reentrant and run_dir in _HELD:
        yield
        return
    lock = _lock_path(run_dir)
    lock.parent.mkdir(parents=True, exist_ok=True)
    me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%d %H:%M:%S")}
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            holder = lock_holder(run_dir)
            if holder is not None:
                raise RunFolderError(
                    f"{run_dir}: in use by process {holder['pid']} on {holder.get('host')} since "
                    f"{holder.get('started')} (lock {lock}); wait for it to finish, or delete the lock if that "
                    "process is gone"
                ) from None
            lock.unlink(missing_ok=True)  # its holder died (or the lock is unreadable): take it over
            continue
        with os.fdopen(fd, "w") as f:
            json.dump(me, f)
        break
    else:
        raise RunFolderError(f"{run_dir}: could not take the lock {lock}")
    _HELD.add(run_dir)
    try:
        yield
    finally:
        _HELD.discard(run_dir)
        lock.unlink(missing_ok=True)
