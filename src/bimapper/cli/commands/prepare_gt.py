"""``bimapper prepare-gt``: compute and cache the map ground truth of a dataset split."""

from __future__ import annotations

import argparse

from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.cli.registry import command


def _arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--split", default="train", choices=["train", "val", "test"])
    parser.add_argument("--out", help="cache folder (default: gt.cache)")
    parser.add_argument("--workers", type=int, default=1, help="worker processes")


@command("prepare-gt", "Compute and cache the map ground truth (BEV + camera planes) of a split", _arguments)
def run(args: argparse.Namespace) -> int:
    from bimapper.engine.prepare import prepare_ground_truth

    if args.out:
        args.overrides = [*args.overrides, f"gt.cache={args.out}"]
    cfg = config_from_args(args)
    done, skipped = prepare_ground_truth(cfg, args.split, args.workers)
    print(f"{args.split}: ground truth of {done} samples computed, {skipped} already cached, in {cfg.gt.cache}")
    return 0
