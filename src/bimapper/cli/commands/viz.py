"""``bimapper viz``: pictures of samples (currently: a synthetic-world sample)."""

from __future__ import annotations

import argparse

from bimapper.cli.app import command
from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.synthetic.dataset import SyntheticDataset, _town
from bimapper.viz.synthetic import plot_synthetic_sample


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("what", choices=["synthetic"], help="what to draw")
    add_config_arguments(parser)
    parser.add_argument("--split", default="train", choices=["train", "val", "test"])
    parser.add_argument("--index", type=int, default=0, help="sample index in the split")
    parser.add_argument("--out", required=True, help="PNG file to write")


@command("viz", "Draw a sample: camera images in rig layout and a top-down view", _arguments)
def run(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)
    ds = SyntheticDataset(cfg, args.split)
    sample = ds[args.index]
    scene, _ = ds.index(args.index)
    town = _town(cfg.seed, args.split, scene % cfg.data.synthetic.towns[args.split])
    print(f"wrote {plot_synthetic_sample(sample, town, args.out)}")
    return 0
