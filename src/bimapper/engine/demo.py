"""The main job on the embedded default, as a library call: :func:`run_demo` renders and caches the
synthetic world (train towns and held-out val towns), caches its map ground truth, trains the config
(``synthetic-demo`` by default), evaluates it with the paper's protocol on the held-out towns, and
writes ``DIR/metrics.json``, ``DIR/metrics.md``, ``DIR/report.md`` (metrics, timings, curves, a
panel), ``DIR/curves.png``, ``DIR/panel.png``, ``DIR/timings.json`` and ``DIR/checkpoints/``."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from bimapper import __version__
from bimapper.config import Config, with_overrides
from bimapper.data.batch import collate
from bimapper.engine.data import make_dataset
from bimapper.engine.evaluate import evaluate
from bimapper.engine.pictures import sample_polylines
from bimapper.engine.predict import Predictor
from bimapper.engine.prepare import prepare_ground_truth
from bimapper.engine.speed import demo_precision
from bimapper.engine.train import engine_precision, train
from bimapper.synthetic.cache import render_split
from bimapper.viz.panels import plot_curves, plot_prediction

__all__ = ["run_demo"]


def _report(cfg: Config, out: Path, times: dict[str, float]) -> str:
    s = cfg.data.synthetic
    return "\n".join(
        [
            f"# bimapper {__version__} demo: {cfg.name}",
            "",
            f"Synthetic world, rig {cfg.data.rig}, {s.towns['train']} train towns ({s.scenes['train']} scenes x "
            f"{s.frames} frames) and {s.towns['val']} held-out val towns; {cfg.train.epochs} epochs of "
            f"{cfg.train.samples_per_epoch} samples, batch {cfg.train.batch_size}, model {cfg.model.name} "
            f"(C = {cfg.model.channels}, {cfg.model.encoder.name} trunks, images {cfg.data.image_size_hw}), "
            f"precision {engine_precision(cfg)}.",
            "",
            "Timings (s): " + ", ".join(f"{k} {v:.0f}" for k, v in times.items()),
            "",
            (out / "metrics.md").read_text(),
            "![curves](curves.png)",
            "",
            "![panel](panel.png)",
            "",
        ]
    )


def run_demo(base: Config, out: str | Path, workers: int = 2, precision: str = "fp32") -> dict[str, Any]:
    """Run the demo of ``base`` into ``out`` (its caches go to ``out/data`` and ``out/gt``); returns the
    held-out metrics (as in ``metrics.json``) with the report text under ``"report"``. Run again into the
    same folder, it reuses the caches and trains afresh (the previous demo run's files are replaced).
    ``precision``: see :func:`bimapper.engine.speed.demo_precision` (``fp32``, the default: the
    experiments' precision; ``auto``: bf16 autocast where the CPU has native bf16, about 1.9x faster
    there and 2.0 +- 0.6 mIoU lower on three seeds, docs/PERFORMANCE.md)."""
    out = Path(out)
    caches = [f"data.synthetic.cache={out / 'data'}", f"gt.cache={out / 'gt'}"]
    cfg = with_overrides(base, [*caches, *demo_precision(precision)])
    times: dict[str, float] = {}
    start = time.perf_counter()
    for split in ("train", "val"):
        render_split(cfg, split, out / "data", workers)
    times["render"] = time.perf_counter() - start

    start = time.perf_counter()
    for split in ("train", "val"):
        prepare_ground_truth(cfg, split)
    times["ground truth"] = time.perf_counter() - start

    start = time.perf_counter()
    _, task = train(cfg, out, force=True)
    times["train"] = time.perf_counter() - start

    start = time.perf_counter()
    predictor = Predictor(task.model, cfg, task.rig)
    metrics = evaluate(predictor, cfg, "val", out, checkpoint=str(out / "checkpoints" / "last.ckpt"))
    times["eval"] = time.perf_counter() - start

    plot_curves(out / "csv" / "metrics.csv", out / "curves.png")
    batch = collate([make_dataset(cfg, "val")[0]])
    outputs = predictor.forward(batch)
    plot_prediction(
        batch,
        outputs,
        predictor.classes,
        predictor.grid,
        cfg.camplane.ipm_grid(),
        out / "panel.png",
        vectors=sample_polylines(cfg, batch, outputs),
    )
    times["total"] = sum(times.values())
    (out / "timings.json").write_text(json.dumps(times, indent=2))
    report = _report(cfg, out, times)
    (out / "report.md").write_text(report)
    return {**metrics, "report": report}
