"""``bimapper viz``: pictures of samples (currently: a synthetic-world sample)."""

from __future__ import annotations

import argparse

from bimapper.cli.app import command
from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.synthetic.dataset import SyntheticDataset, _town
from bimapper.viz.synthetic import plot_synthetic_sample


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "what", choices=["synthetic", "gt"], help="what to draw: a synthetic sample, or its ground truth"
    )
    add_config_arguments(parser)
    parser.add_argument("--split", default="train", choices=["train", "val", "test"])
    parser.add_argument("--index", type=int, default=0, help="sample index in the split")
    parser.add_argument("--out", required=True, help="PNG file to write")


@command(
    "viz",
    "Draw a sample (cameras + top-down view) or its ground truth (vectors in the cameras, BEV, planes)",
    _arguments,
)
def run(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)
    ds = SyntheticDataset(cfg, args.split)
    sample = ds[args.index]
    if args.what == "gt":
        from bimapper.data.classes import get_class_set
        from bimapper.gt.provider import GTProvider
        from bimapper.viz.gt import plot_gt

        provider = GTProvider(cfg)
        path = plot_gt(
            provider.attach(sample),
            provider.vectors(sample),
            get_class_set(cfg.data.classes),
            provider.grid,
            provider.plane,
            args.out,
        )
        print(f"wrote {path}")
        return 0
    scene, _ = ds.index(args.index)
    town = _town(cfg.seed, args.split, scene % cfg.data.synthetic.towns[args.split])
    print(f"wrote {plot_synthetic_sample(sample, town, args.out)}")
    return 0
