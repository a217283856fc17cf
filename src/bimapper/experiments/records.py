"""Result records (``RESULTS/<experiment>/<variant>/seed<k>.json``): read with checks, written sealed.

A record is read only when it is a JSON object with its identity (``config_hash``) and metrics that
agree with themselves: ``metrics.miou`` (and each band's mIoU) must be the mean of the scored
classes' IoUs, so a hand-edited headline number is refused. Records written since the checksum was
introduced carry ``metrics_sha256``, the SHA-256 of their canonical metrics JSON, and any change to
any metric is refused. A checksum is no signature: it catches edits and corruption, not a forger.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

from bimapper.data.classes import get_class_set
from bimapper.errors import ConfigError, DatasetError
from bimapper.files import read_json

__all__ = ["RecordError", "metrics_checksum", "read_record", "seal"]

_TOLERANCE = 1e-9
_ADVICE = " (delete it to run that (variant, seed) again, or restore it from git)"


class RecordError(DatasetError):
    """A result record is unreadable or inconsistent (the message names the file)."""


def metrics_checksum(metrics: dict[str, Any]) -> str:
    """SHA-256 of ``metrics`` as canonical JSON (sorted keys, no white space)."""
    return hashlib.sha256(json.dumps(metrics, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def seal(record: dict[str, Any]) -> dict[str, Any]:
    """``record`` with ``metrics_sha256`` set from its metrics."""
    return {**record, "metrics_sha256": metrics_checksum(record["metrics"])}


def _mean_of(iou: Any, scored: tuple[int, ...], where: str) -> float:
    if not isinstance(iou, list) or not all(isinstance(v, (int, float)) for v in iou) or len(iou) <= max(scored):
        raise RecordError(f"{where}: expected a list of per-class IoUs, got {str(iou)[:80]}{_ADVICE}")
    return sum(iou[i] for i in scored) / len(scored)


def _check_metrics(path: Path, metrics: Any) -> None:
    if not isinstance(metrics, dict):
        raise RecordError(f"result record {path}: 'metrics' is not an object{_ADVICE}")
    for key in ("miou", "iou", "class_set"):
        if key not in metrics:
            raise RecordError(f"result record {path}: metrics.{key} is missing{_ADVICE}")
    try:
        scored = get_class_set(metrics["class_set"]).scored
    except (ConfigError, TypeError):
        raise RecordError(f"result record {path}: metrics.class_set {metrics['class_set']!r:.60} is unknown") from None
    pairs = [("miou", "iou")] + [(k, "iou_" + k[len("miou_") :]) for k in metrics if k.startswith("miou_")]
    for mean_key, iou_key in pairs:
        stated = metrics.get(mean_key)
        if not isinstance(stated, (int, float)) or isinstance(stated, bool) or not math.isfinite(stated):
            raise RecordError(f"result record {path}: metrics.{mean_key} is not a number{_ADVICE}")
        mean = _mean_of(metrics.get(iou_key), scored, f"result record {path}: metrics.{iou_key}")
        if abs(mean - stated) > _TOLERANCE:
            raise RecordError(
                f"result record {path}: metrics.{mean_key} is {stated:.6f} but the mean of its class IoUs "
                f"(metrics.{iou_key}) is {mean:.6f}: the record was edited or corrupted{_ADVICE}"
            )


def read_record(path: str | Path) -> dict[str, Any]:
    """The record at ``path``, checked (see the module docstring); :class:`RecordError` names the file."""
    path = Path(path)
    try:
        record = read_json(path, "result record", _ADVICE)
    except DatasetError as exc:
        raise RecordError(str(exc)) from None
    if not isinstance(record.get("config_hash"), str):
        raise RecordError(f"result record {path}: no config_hash (not a bimapper result record?){_ADVICE}")
    _check_metrics(path, record.get("metrics"))
    stored = record.get("metrics_sha256")
    if stored is not None and stored != metrics_checksum(record["metrics"]):
        raise RecordError(
            f"result record {path}: its metrics do not match their checksum metrics_sha256: the record was "
            f"edited or corrupted{_ADVICE}"
        )
    return record
