"""``bimapper export-nuscenes``: write synthetic-world splits as a nuScenes-format (v1.0-mini) dataset."""

from __future__ import annotations

import argparse

from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.cli.registry import command


def _arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--out", required=True, help="output dataroot")
    parser.add_argument(
        "--train-scenes", type=int, help="train scenes (default: data.synthetic.scenes.train, at most 8)"
    )
    parser.add_argument("--val-scenes", type=int, help="val scenes (default: data.synthetic.scenes.val, at most 2)")
    parser.add_argument("--train-towns", type=int, help="train towns (default: data.synthetic.towns.train, at most 3)")
    parser.add_argument("--frames", type=int, help="keyframes per scene (default: data.synthetic.frames)")
    parser.add_argument("--quality", type=int, default=95, help="JPEG quality (default 95)")


@command("export-nuscenes", "Write synthetic-world train/val scenes as a nuScenes v1.0-mini dataset", _arguments)
def run(args: argparse.Namespace) -> int:
    from bimapper.synthetic.export.nuscenes import export_config, export_nuscenes

    cfg = export_config(config_from_args(args), args.train_scenes, args.val_scenes, args.train_towns, args.frames)
    info = export_nuscenes(cfg, args.out, quality=args.quality)
    towns_text = ", ".join(f"{k} = {v}" for k, v in info["towns"].items())
    print(f"wrote {len(info['scenes'])} scenes ({info['version']}) to {args.out}; maps: {towns_text}")
    print(
        f"load it with --set data.dataset=nuscenes --set data.root={args.out} --set data.nuscenes.version=v1.0-mini "
        "--set 'data.nuscenes.splits={train: mini_train, val: mini_val}'"
    )
    return 0
