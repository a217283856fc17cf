"""``bimapper bench``: model size, MACs and timing for a config (figures for docs/PERFORMANCE.md)."""

from __future__ import annotations

import argparse
import json
import platform

import torch

from bimapper.bench import model_report, time_model
from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.cli.registry import command


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("what", choices=["model", "trunk", "synthetic", "gt", "loader"], help="what to benchmark")
    add_config_arguments(parser)
    parser.add_argument("--device", default="cpu", help="torch device (default cpu)")
    parser.add_argument("--threads", type=int, default=2, help="CPU threads (default 2)")
    parser.add_argument("--batch-size", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=10, help="timed runs; the median is reported")
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--no-train", action="store_true", help="time the forward only")
    parser.add_argument("--workers", type=int, default=2, help="'loader': DataLoader worker processes (default 2)")
    parser.add_argument("--split", default="train", help="'loader': the split to read (default train)")
    parser.add_argument(
        "--trunks",
        default="efficientnet_b0,regnetx_004,regnetx_002",
        help="'trunk': comma-separated timm trunk names, timed alternately (default %(default)s)",
    )
    parser.add_argument("--json", help="also write the figures to this JSON file")


@command(
    "bench",
    "Benchmark a model (parameters, MACs, latency), image trunks, synthetic rendering, ground truth or loading",
    _arguments,
)
def run(args: argparse.Namespace) -> int:
    torch.set_num_threads(args.threads)
    cfg = config_from_args(args)
    if args.what == "synthetic":
        return _synthetic(cfg, args)
    if args.what == "gt":
        return _gt(cfg, args)
    if args.what == "loader":
        return _loader(cfg, args)
    if args.what == "trunk":
        return _trunk(cfg, args)
    report = model_report(cfg)
    print(
        f"config '{cfg.name}', model '{cfg.model.name}', torch {torch.__version__}, {platform.processor() or 'cpu'}, "
        f"{args.threads} threads, device {args.device}"
    )
    print(f"{'module':<28}{'parameters':>14}{'GMAC/sample':>14}")
    for name, count in report["parameters"]:
        macs = report["macs"].get(name, 0.0)
        print(f"{name:<28}{count / 1e6:>13.3f}M{macs / 1e9:>14.3f}")
    print(f"{'total (trainable)':<28}{report['total_parameters'] / 1e6:>13.3f}M{report['macs']['total'] / 1e9:>14.3f}")
    timing = time_model(cfg, args.device, args.batch_size, args.repeats, args.warmup, train=not args.no_train)
    line = f"batch {args.batch_size}: forward median {timing['forward_s'] * 1e3:.1f} ms"
    if "train_step_s" in timing:
        line += f", training step median {timing['train_step_s'] * 1e3:.1f} ms"
    print(line + f" (median of {args.repeats} after {args.warmup} warm-up)")
    _write_json(
        args,
        cfg,
        {
            "threads": args.threads,
            "device": args.device,
            **timing,
            "total_parameters": report["total_parameters"],
            "macs": report["macs"]["total"],
        },
    )
    return 0


def _trunk(cfg, args: argparse.Namespace) -> int:
    from bimapper.bench import time_trunks

    names = [n.strip() for n in args.trunks.split(",") if n.strip()]
    batch = max(args.batch_size, 1)
    rows = time_trunks(cfg, names, batch, args.repeats, args.warmup)
    h, w = cfg.data.image_size_hw
    print(
        f"bare timm trunks, forward + backward of batch {batch} x the rig's cameras at {h} x {w}, "
        f"channels-last, {args.threads} threads (median of {args.repeats}, timed alternately):"
    )
    for row in rows:
        print(f"{row['trunk']:<28}{row['parameters'] / 1e6:>9.2f}M{row['step_s'] * 1e3:>10.1f} ms")
    _write_json(args, cfg, {"threads": args.threads, "trunks": rows})
    return 0


def _synthetic(cfg, args: argparse.Namespace) -> int:
    from bimapper.bench.synthetic import time_synthetic

    torch.set_num_threads(1)
    figures = time_synthetic(cfg, samples=args.repeats, warmup=max(args.warmup, 1))
    h, w = cfg.data.image_size_hw
    print(
        f"synthetic world, rig {cfg.data.rig}, {w} x {h} px, supersample {cfg.data.synthetic.supersample}, one core: "
        f"{figures['sample_s'] * 1e3:.1f} ms per sample (median of {args.repeats}), "
        f"{figures['samples_per_s']:.1f} samples/s"
    )
    _write_json(args, cfg, {"image_size_hw": [h, w], **figures})
    return 0


def _gt(cfg, args: argparse.Namespace) -> int:
    from bimapper.bench.gt import time_gt

    f = time_gt(cfg)
    print(
        f"ground truth (BEV {cfg.grid.build().shape} + {cfg.camplane.asl_grid().shape} planes of rig {cfg.data.rig}), "
        f"town of {f['records']} map records, {f['samples']} samples, one thread: indexed {f['indexed_ms']:.1f} ms, "
        f"scanning {f['scan_ms']:.1f} ms per sample (medians), {f['speedup']:.1f}x; identical rasters and plane "
        f"targets in {f['identical']} of {f['samples']} samples; "
        f"BEV raster alone: indexed {f['bev_indexed_ms']:.1f} ms, "
        f"scanning {f['bev_scan_ms']:.1f} ms, {f['bev_speedup']:.1f}x"
    )
    _write_json(args, cfg, f)
    return 0


def _loader(cfg, args: argparse.Namespace) -> int:
    from bimapper.bench.loader import time_loader

    f = time_loader(cfg, args.split, workers=args.workers, batch_size=max(args.batch_size, 1))
    h, w = f["image_size_hw"]
    print(
        f"{f['dataset']} {args.split} ({f['samples']} samples, {f['cameras']} x 3 x {h} x {w}): ground-truth cache "
        f"preparation {f['gt_prepare_s'] * 1e3:.1f} ms per sample (median, one process); loading with cached ground "
        f"truth, {f['workers']} workers, batch {f['batch_size']}: {f['samples_per_s']:.1f} samples/s "
        f"({f['timed_samples']} samples timed)"
    )
    _write_json(args, cfg, f)
    return 0


def _write_json(args: argparse.Namespace, cfg, figures: dict) -> None:
    """Write ``figures`` (with the config name) to ``--json`` when given."""
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"config": cfg.name, **figures}, fh, indent=2)
