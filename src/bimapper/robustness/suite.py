"""The robustness benchmark (``bimapper robustness``): one checkpoint, three suites, one record.

* ``rigs``: held-out towns rendered with rigs training never saw (:data:`~.rigs.HELD_OUT_RIGS` and
  the 4-camera robot fed through the nearest-yaw camera-slot map), the correct calibration given.
  Needs a dataset that renders (the synthetic world).
* ``calibration``: the nominal images, the model given calibration with an error
  (:data:`~.rigs.CALIBRATION_ERRORS`, per camera and for the whole rig). Equivalent to images from a
  perturbed rig described by the nominal calibration; any dataset.
* ``corruptions``: MapBench's camera corruptions (:mod:`.corruptions`) at three severities; any dataset.

Every evaluation scores the same first ``limit`` samples of ``split`` (IoU of the class set's
protocol, no Chamfer) so that the drops are paired differences.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bimapper.config import Config, with_overrides
from bimapper.data.batch import collate
from bimapper.data.classes import get_class_set
from bimapper.deploy.slots import parse_slot_map, remap_cameras, remap_sample
from bimapper.engine.data import make_dataset
from bimapper.engine.evaluate import accumulate
from bimapper.engine.predict import Predictor
from bimapper.errors import ConfigError
from bimapper.metrics import BEVMetrics
from bimapper.rigs import load_rig
from bimapper.robustness.corruptions import CORRUPTIONS, SEVERITIES, corrupt_cameras
from bimapper.robustness.rigs import (
    CALIBRATION_ERRORS,
    HELD_OUT_RIGS,
    apply_variant,
    nearest_yaw_slots,
    perturb_extrinsics,
    robot_rig,
)

__all__ = ["SUITES", "RobustnessOptions", "run_robustness", "score"]

SUITES = ("rigs", "calibration", "corruptions")
RENDERING_DATASETS = ("synthetic",)


@dataclass(frozen=True)
class RobustnessOptions:
    suites: tuple[str, ...] = SUITES
    split: str = "val"
    limit: int | None = 40
    batch_size: int = 4
    seed: int = 0
    corruptions: tuple[str, ...] | None = None  # the corruption suite's subset (None: all of CORRUPTIONS)


Sample = dict[str, Any]


def _batches(samples: Iterable[Sample], size: int) -> Iterable[dict]:
    """Collated batches of ``size`` consecutive samples (the last one may be smaller)."""
    chunk: list[Sample] = []
    for sample in samples:
        chunk.append(sample)
        if len(chunk) == size:
            yield collate(chunk)
            chunk = []
    if chunk:
        yield collate(chunk)


def score(predictor: Predictor, samples: Iterable[Sample], cfg: Config, batch_size: int = 4) -> dict[str, Any]:
    """mIoU and per-class IoU of ``predictor`` on ``samples`` (dicts with targets), in batches; a temporal
    model streams them one by one in order, its memory carried from frame to frame (as ``eval`` does)."""
    classes = get_class_set(cfg.data.classes)
    if getattr(predictor.model, "temporal", False):
        batch_size = 1
    items = iter(samples)
    batches = iter(lambda: [s for _, s in zip(range(batch_size), items, strict=False)], [])
    out = accumulate(
        predictor, (collate(chunk) for chunk in batches), BEVMetrics(classes, cfg.grid.build(), chamfer=False)
    )
    return {
        "miou": float(out["miou"]),
        "iou": {classes.names[i]: float(out["iou"][i]) for i in classes.scored},
        "samples": int(out["samples"]),
    }


def _load(cfg: Config, split: str, limit: int | None) -> list[Sample]:
    ds = make_dataset(cfg, split)
    n = len(ds) if limit is None else min(limit, len(ds))
    return [ds[i] for i in range(n)]


def _previous(samples: Sequence[Sample], i: int) -> np.ndarray | None:
    """The images of the frame before sample ``i`` in the split's order, if it is the same scene."""
    if i == 0:
        return None
    a, b = samples[i - 1]["meta"], samples[i]["meta"]
    same = a.get("scene", a.get("scene_token")) == b.get("scene", b.get("scene_token"))
    return samples[i - 1]["images"].numpy() if same else None


def _corrupted(samples: Sequence[Sample], name: str, severity: int, seed: int) -> Iterable[Sample]:
    for i, s in enumerate(samples):
        out = dict(s)
        base = seed * 1_000_003 + i * 101 + severity * 7 + list(CORRUPTIONS).index(name)
        prev = _previous(samples, i)
        out["images"] = torch.from_numpy(corrupt_cameras(name, s["images"].numpy(), severity, base, prev))
        if "images_ipm" in s:
            prev_ipm = samples[i - 1]["images_ipm"].numpy() if prev is not None else None
            out["images_ipm"] = torch.from_numpy(
                corrupt_cameras(name, s["images_ipm"].numpy(), severity, base, prev_ipm)
            )
        yield out


def _miscalibrated(samples: Sequence[Sample], kind: str, magnitude: float, scope: str, seed: int) -> Iterable[Sample]:
    for i, s in enumerate(samples):
        out = dict(s)
        e = perturb_extrinsics(s["ego_T_cam"].double().numpy(), kind, magnitude, scope, seed * 7919 + i)
        out["ego_T_cam"] = torch.from_numpy(e).to(s["ego_T_cam"].dtype)
        yield out


def _rig_config(cfg: Config, rig_path: Path) -> Config:
    # rendered afresh: the image and GT caches hold the nominal rig's samples
    return with_overrides(cfg, [f"data.rig={rig_path}", "data.synthetic.cache=null", "gt.cache=null"])


def run_robustness(
    predictor: Predictor,
    options: RobustnessOptions,
    out_dir: str | Path,
    cfg: Config | None = None,
    log: Callable[[str], None] = print,
    checkpoint: str = "",
) -> dict[str, Any]:
    """Run the suites on ``predictor`` (evaluated on ``cfg``, default its own config); write
    ``out_dir/robustness.json`` and return the record (``bimapper.robustness.report`` renders it)."""
    unknown = sorted(set(options.suites) - set(SUITES))
    if unknown:
        raise ConfigError(f"--suite: {unknown} unknown; suites: {', '.join(SUITES)} (or all)")
    cfg = cfg or predictor.cfg
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    record: dict[str, Any] = {
        "model": cfg.model.name,
        "checkpoint": checkpoint,
        "dataset": cfg.data.dataset,
        "split": options.split,
        "limit": options.limit,
        "seed": options.seed,
        "classes": get_class_set(cfg.data.classes).name,
        "suites": list(options.suites),
    }
    nominal = _load(cfg, options.split, options.limit)
    record["nominal"] = score(predictor, nominal, cfg, options.batch_size)
    log(f"nominal: mIoU {100 * record['nominal']['miou']:.1f} on {len(nominal)} samples")
    clean = record["nominal"]["miou"]

    if "rigs" in options.suites:
        if cfg.data.dataset not in RENDERING_DATASETS:
            record["rigs"] = {"skipped": f"dataset '{cfg.data.dataset}' cannot render other rigs (synthetic can)"}
        else:
            record["rigs"] = _rig_suite(predictor, cfg, options, out, clean, log)
    if "calibration" in options.suites:
        rows = []
        for err in CALIBRATION_ERRORS:
            for scope in ("camera", "rig"):
                for m in err.magnitudes:
                    r = score(
                        predictor, _miscalibrated(nominal, err.kind, m, scope, options.seed), cfg, options.batch_size
                    )
                    rows.append(
                        {
                            "kind": err.kind,
                            "unit": err.unit,
                            "scope": scope,
                            "magnitude": m,
                            **r,
                            "drop": r["miou"] - clean,
                        }
                    )
                    log(f"calibration {err.kind} {m:g} {err.unit} ({scope}): mIoU {100 * r['miou']:.1f}")
        record["calibration"] = rows
    if "corruptions" in options.suites:
        rows = []
        names = list(CORRUPTIONS) if options.corruptions is None else list(options.corruptions)
        unknown = sorted(set(names) - set(CORRUPTIONS))
        if unknown:
            raise ConfigError(f"corruptions: {unknown} unknown; corruptions: {', '.join(CORRUPTIONS)}")
        for name in names:
            for sev in SEVERITIES:
                r = score(predictor, _corrupted(nominal, name, sev, options.seed), cfg, options.batch_size)
                rows.append({"corruption": name, "severity": sev, **r, "drop": r["miou"] - clean})
                log(f"corruption {name} severity {sev}: mIoU {100 * r['miou']:.1f}")
        record["corruptions"] = rows
    record["wall_s"] = round(time.perf_counter() - t0, 1)
    (out / "robustness.json").write_text(json.dumps(record, indent=2))
    return record


def _rig_suite(
    predictor: Predictor, cfg: Config, options: RobustnessOptions, out: Path, clean: float, log: Callable[[str], None]
) -> list[dict[str, Any]]:
    rig_dir = out / "rigs"
    rig_dir.mkdir(exist_ok=True)
    base = load_rig(cfg.data.rig)
    rows = []
    for variant in HELD_OUT_RIGS:
        path = rig_dir / f"{variant.name}.json"
        path.write_text(json.dumps(apply_variant(base, variant).to_dict(), indent=1))
        samples = _load(_rig_config(cfg, path), options.split, options.limit)
        r = score(predictor, samples, cfg, options.batch_size)
        rows.append({"rig": variant.name, "description": variant.description, **r, "drop": r["miou"] - clean})
        log(f"rig {variant.name}: mIoU {100 * r['miou']:.1f}")
    robot = robot_rig(base.image_size_hw)
    path = rig_dir / f"{robot.name}.json"
    path.write_text(json.dumps(robot.to_dict(), indent=1))
    slots = parse_slot_map(nearest_yaw_slots(predictor.rig, robot))
    model_rig, index = remap_cameras(robot, predictor.rig, slots)
    samples = [
        remap_sample(s, index, model_rig.camera_names)
        for s in _load(_rig_config(cfg, path), options.split, options.limit)
    ]
    r = score(predictor, samples, cfg, options.batch_size)
    rows.append(
        {
            "rig": robot.name,
            "description": "4 level cameras (front, left, right, back) at 1.0 m, 80 deg wide, fed into the slots "
            "by nearest optical-axis yaw: " + ", ".join(f"{k}<-{v}" for k, v in slots.as_dict().items()),
            **r,
            "drop": r["miou"] - clean,
        }
    )
    log(f"rig {robot.name}: mIoU {100 * r['miou']:.1f}")
    return rows
