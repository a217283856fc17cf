"""``bimapper demo``: the main job on the embedded default, end to end (:func:`bimapper.engine.demo.run_demo`)."""

from __future__ import annotations

import argparse

from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.cli.registry import command


def _arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.set_defaults(default_config="synthetic-demo")
    parser.add_argument("--out", default="runs/demo", help="output folder (default: runs/demo)")
    parser.add_argument("--workers", type=int, default=2, help="rendering processes")
    parser.add_argument(
        "--precision",
        default="fp32",
        choices=["auto", "fp32", "bf16"],
        help="fp32 (default): the experiments' precision; auto: bf16 autocast on a GPU and on a CPU with native "
        "bf16 (AVX512-BF16 / AMX), there about 1.9x faster and 2.0 +- 0.6 mIoU lower (docs/PERFORMANCE.md)",
    )


@command("demo", "Render the synthetic world, train the demo model, evaluate on held-out towns, report", _arguments)
def run(args: argparse.Namespace) -> int:
    from bimapper.engine.demo import run_demo

    metrics = run_demo(config_from_args(args), args.out, args.workers, args.precision)
    print(metrics["report"])
    print(f"held-out mIoU {100 * metrics['miou']:.1f}; wrote {args.out}/report.md, metrics.json, checkpoints/")
    return 0
