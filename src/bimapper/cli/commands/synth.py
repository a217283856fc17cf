"""``bimapper synth``: render a synthetic-world split to disk (resumable, with a progress bar)."""

from __future__ import annotations

import argparse

from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.cli.registry import command


def _size(text: str) -> list[int]:
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size: expected HxW, e.g. 128x352, got '{text}'") from None
    return [h, w]


def _arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--rig", help="bundled rig name or rig JSON (default: data.rig)")
    parser.add_argument("--split", default="train", choices=["train", "val", "test"])
    parser.add_argument("--towns", type=int, help="towns in this split (default: data.synthetic.towns)")
    parser.add_argument("--scenes", type=int, help="scenes (default: data.synthetic.scenes)")
    parser.add_argument("--frames", type=int, help="frames per scene (default: data.synthetic.frames)")
    parser.add_argument("--size", type=_size, help="image size HxW (default: data.image_size_hw)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--workers", type=int, default=1, help="worker processes")


def _overrides(args: argparse.Namespace) -> list[str]:
    """The ``--set`` overrides plus those the convenience flags stand for."""
    flags = {
        "data.rig": args.rig,
        f"data.synthetic.towns.{args.split}": args.towns,
        f"data.synthetic.scenes.{args.split}": args.scenes,
        "data.synthetic.frames": args.frames,
        "data.image_size_hw": f"[{args.size[0]}, {args.size[1]}]" if args.size else None,
    }
    return [*args.overrides, *(f"{k}={v}" for k, v in flags.items() if v)]


@command("synth", "Render a synthetic-world split to disk (lossless PNG + JSON), resumable", _arguments)
def run(args: argparse.Namespace) -> int:
    from bimapper.synthetic.cache import render_split

    args.overrides = _overrides(args)
    rendered, skipped = render_split(config_from_args(args), args.split, args.out, args.workers)
    print(f"{args.split}: {rendered} samples rendered, {skipped} already there, in {args.out}")
    return 0
