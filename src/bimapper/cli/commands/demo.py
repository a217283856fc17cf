"""``bimapper demo``: the main job on the embedded default, end to end.

Renders and caches the synthetic world (train towns and held-out val towns), caches its map
ground truth, trains the
``synthetic-demo`` preset, evaluates it with the paper's protocol on the held-out towns, and writes
``DIR/metrics.json``, ``DIR/metrics.md``, ``DIR/report.md`` (metrics, timings, curves, a panel),
``DIR/curves.png``, ``DIR/panel.png`` and ``DIR/checkpoints/``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from bimapper import __version__
from bimapper.cli.app import command
from bimapper.cli.commands.common import add_config_arguments


def _arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.set_defaults(config="synthetic-demo")
    parser.add_argument("--out", default="runs/demo", help="output folder (default: runs/demo)")
    parser.add_argument("--workers", type=int, default=2, help="rendering processes")


@command("demo", "Render the synthetic world, train the demo model, evaluate on held-out towns, report", _arguments)
def run(args: argparse.Namespace) -> int:
    import torch

    from bimapper.cli.commands.common import config_from_args
    from bimapper.cli.commands.prepare_gt import prepare_split
    from bimapper.cli.commands.synth import render_split
    from bimapper.config import with_overrides
    from bimapper.data.batch import collate
    from bimapper.data.classes import get_class_set
    from bimapper.engine import make_dataset, train
    from bimapper.engine.evaluate import evaluate
    from bimapper.viz.panels import plot_curves, plot_prediction

    out = Path(args.out)
    base = config_from_args(args)
    cfg = with_overrides(base, [f"data.synthetic.cache={out / 'data'}", f"gt.cache={out / 'gt'}"])
    times: dict[str, float] = {}
    start = time.perf_counter()
    for split in ("train", "val"):
        render_split(cfg, split, out / "data", args.workers)
    times["render"] = time.perf_counter() - start

    start = time.perf_counter()
    for split in ("train", "val"):
        prepare_split(cfg, split)
    times["ground truth"] = time.perf_counter() - start

    start = time.perf_counter()
    trainer, task = train(cfg, out)
    times["train"] = time.perf_counter() - start

    start = time.perf_counter()
    metrics = evaluate(task.model, cfg, "val", out, checkpoint=str(out / "checkpoints" / "last.ckpt"))
    times["eval"] = time.perf_counter() - start

    plot_curves(out / "csv" / "metrics.csv", out / "curves.png")
    val = make_dataset(cfg, "val")
    batch = collate([val[0]])
    task.model.eval()
    with torch.no_grad():
        outputs = task.model(batch)
    plot_prediction(
        batch, outputs, get_class_set(cfg.data.classes), cfg.grid.build(), cfg.camplane.ipm_grid(), out / "panel.png"
    )
    times["total"] = sum(times.values())
    (out / "timings.json").write_text(json.dumps(times, indent=2))
    report = [
        f"# bimapper {__version__} demo: {cfg.name}",
        "",
        f"Synthetic world, rig {cfg.data.rig}, {cfg.data.synthetic.towns['train']} train towns "
        f"({cfg.data.synthetic.scenes['train']} scenes x {cfg.data.synthetic.frames} frames) and "
        f"{cfg.data.synthetic.towns['val']} held-out val towns; {cfg.train.epochs} epochs of "
        f"{cfg.train.samples_per_epoch} samples, batch {cfg.train.batch_size}, model {cfg.model.name} "
        f"(C = {cfg.model.channels}, {cfg.model.encoder.name} trunks, images {cfg.data.image_size_hw}).",
        "",
        "Timings (s): " + ", ".join(f"{k} {v:.0f}" for k, v in times.items()),
        "",
        (out / "metrics.md").read_text(),
        "![curves](curves.png)",
        "",
        "![panel](panel.png)",
        "",
    ]
    (out / "report.md").write_text("\n".join(report))
    print("\n".join(report))
    print(f"held-out mIoU {100 * metrics['miou']:.1f}; wrote {out}/report.md, metrics.json, checkpoints/")
    return 0
