"""``bimapper bench``: model size, MACs and timing for a config (figures for docs/PERFORMANCE.md)."""

from __future__ import annotations

import argparse
import json

from bimapper.bench.report import BENCHMARKS, BenchOptions
from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.cli.registry import command


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("what", choices=BENCHMARKS, help="what to benchmark")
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
        default=",".join(BenchOptions.trunks),
        help="'trunk': comma-separated timm trunk names, timed alternately (default %(default)s)",
    )
    parser.add_argument(
        "--checkpoint", help="'latency': time this checkpoint's model (default: the config's, random weights)"
    )
    parser.add_argument(
        "--backends",
        default="eager,memory,compile,onnxruntime",
        help="'latency': comma-separated backends to time (default %(default)s; eager always runs; memory: the "
        "per-frame streaming step with the BEV memory)",
    )
    parser.add_argument(
        "--onnx", help="'latency': time this ONNX export of the checkpoint with onnxruntime instead of exporting it"
    )
    parser.add_argument(
        "--compare",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="'train': time setting B = the config plus these overrides against A = the config, steps alternated "
        "(repeatable); without it 'train' profiles the parts of one step",
    )
    parser.add_argument("--json", help="also write the figures to this JSON file")


@command(
    "bench",
    "Benchmark a model (parameters, MACs, step time), inference latency (eager / compile / onnxruntime), image "
    "trunks, synthetic rendering, ground truth or loading",
    _arguments,
)
def run(args: argparse.Namespace) -> int:
    from bimapper.bench.report import run_benchmark

    trunks = tuple(n.strip() for n in args.trunks.split(",") if n.strip())
    options = BenchOptions(
        args.device,
        args.threads,
        args.batch_size,
        args.repeats,
        args.warmup,
        not args.no_train,
        args.workers,
        args.split,
        trunks,
        args.checkpoint,
        tuple(b.strip() for b in args.backends.split(",") if b.strip()),
        tuple(args.compare),
        args.onnx,
    )
    cfg = config_from_args(args)
    text, figures = run_benchmark(args.what, cfg, options)
    print(text)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"config": cfg.name, **figures}, fh, indent=2)
    return 0
