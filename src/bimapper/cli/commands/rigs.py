"""``bimapper rigs``: list the bundled rigs, or validate and describe one (name or JSON path)."""

from __future__ import annotations

import argparse

from bimapper.cli.registry import command
from bimapper.rigs import bundled_rigs, load_rig


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("rig", nargs="?", help="bundled rig name or rig JSON path (docs/rigs.md)")


@command("rigs", "List bundled camera rigs, or check and describe one", _arguments)
def run(args: argparse.Namespace) -> int:
    if args.rig is not None:
        print(load_rig(args.rig).describe())
        return 0
    for name in bundled_rigs():
        rig = load_rig(name)
        print(f"{name}: {len(rig)} cameras, {rig.image_size_hw[1]} x {rig.image_size_hw[0]} px")
    return 0
