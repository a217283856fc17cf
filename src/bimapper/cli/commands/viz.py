"""``bimapper viz``: pictures of samples, their ground truth, predictions and the rig's camera planes."""

from __future__ import annotations

import argparse

from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.cli.registry import command
from bimapper.errors import ConfigError


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "what",
        choices=["synthetic", "gt", "prediction", "camera-planes", "realism", "drive"],
        help="a synthetic sample, its ground truth, a checkpoint's prediction for it, the rig's camera planes, or "
        "the realistic world's switches one by one (a frame of --index's scene)",
    )
    parser.add_argument("--checkpoint", help="for 'prediction': the checkpoint (its config is used)")
    add_config_arguments(parser)
    parser.add_argument("--split", default="train", choices=["train", "val", "test"])
    parser.add_argument("--index", type=int, default=0, help="sample index in the split")
    parser.add_argument("--scene", type=int, default=0, help="for 'drive': the scene of --split to walk")
    parser.add_argument("--frames", type=int, help="for 'drive': the first N frames (default: the whole scene)")
    parser.add_argument("--out", required=True, help="PNG file to write ('drive': a .gif or .mp4 clip)")


@command(
    "viz",
    "Draw a sample (cameras + top-down view) or its ground truth (vectors in the cameras, BEV, planes)",
    _arguments,
)
def run(args: argparse.Namespace) -> int:
    from bimapper.engine import pictures

    if args.what == "drive":
        if not args.checkpoint:
            raise ConfigError("--checkpoint: required for 'viz drive'")
        path = pictures.draw_drive(args.checkpoint, args.overrides, args.split, args.scene, args.out, args.frames)
    elif args.what == "prediction":
        if not args.checkpoint:
            raise ConfigError("--checkpoint: required for 'viz prediction'")
        path = pictures.draw_prediction(args.checkpoint, args.overrides, args.split, args.index, args.out)
    elif args.what == "camera-planes":
        path = pictures.draw_camera_planes(config_from_args(args), args.out)
    elif args.what == "realism":
        path = pictures.draw_realism(config_from_args(args), args.split, args.index, args.out)
    elif args.what == "gt":
        path = pictures.draw_gt(config_from_args(args), args.split, args.index, args.out)
    else:
        path = pictures.draw_synthetic(config_from_args(args), args.split, args.index, args.out)
    print(f"wrote {path}")
    return 0
