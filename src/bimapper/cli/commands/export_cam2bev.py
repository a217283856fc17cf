"""``bimapper export-cam2bev``: write synthetic-world splits in the Cam2BEV 1_FRLR layout."""

from __future__ import annotations

import argparse

from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.cli.registry import command
from bimapper.config import with_overrides


def _arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--out", required=True, help="output folder (gets train/ and val/)")
    parser.add_argument("--train-scenes", type=int, help="train scenes (default: data.synthetic.scenes.train)")
    parser.add_argument("--val-scenes", type=int, help="val scenes (default: data.synthetic.scenes.val)")
    parser.add_argument("--frames", type=int, help="frames per scene (default: data.synthetic.frames)")


@command("export-cam2bev", "Write synthetic-world train/val scenes in the Cam2BEV 1_FRLR layout", _arguments)
def run(args: argparse.Namespace) -> int:
    from bimapper.synthetic.export.cam2bev import export_cam2bev

    cfg = config_from_args(args)
    overrides = [
        f"data.synthetic.scenes.{split}={n}"
        for split, n in (("train", args.train_scenes), ("val", args.val_scenes))
        if n is not None
    ]
    if args.frames is not None:
        overrides.append(f"data.synthetic.frames={args.frames}")
    n = export_cam2bev(with_overrides(cfg, overrides), args.out)
    print(f"wrote {n} samples to {args.out}; train on it with --config cam2bev-tiny --set data.root={args.out}")
    return 0
