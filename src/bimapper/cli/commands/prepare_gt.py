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
    parser.add_argument(
        "--coverage",
        type=int,
        metavar="EVERY",
        help="instead of caching: print how much map the ground truth holds per distance band over every "
        "EVERY-th sample of the split (is the map there as far as the grid reaches?)",
    )


@command("prepare-gt", "Compute and cache the map ground truth (BEV + camera planes) of a split", _arguments)
def run(args: argparse.Namespace) -> int:
    from bimapper.engine.prepare import prepare_ground_truth

    if args.out:
        args.overrides = [*args.overrides, f"gt.cache={args.out}"]
    cfg = config_from_args(args)
    if args.coverage is not None:
        from bimapper.gt.coverage import band_coverage

        rows = band_coverage(cfg, args.split, args.coverage)
        print(f"{args.split}, every {args.coverage}. sample: map ground truth per distance band")
        print("| band | cells marked | samples with map |\n|---|---|---|")
        for r in rows:
            band = f"{r.band_m[0]:.0f}-{r.band_m[1]:.0f} m"
            print(f"| {band} | {100 * r.cell_share:.1f}% | {100 * r.sample_share:.0f}% |")
        return 0
    done, skipped = prepare_ground_truth(cfg, args.split, args.workers)
    print(f"{args.split}: ground truth of {done} samples computed, {skipped} already cached, in {cfg.gt.cache}")
    return 0
