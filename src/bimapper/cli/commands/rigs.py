"""``bimapper rigs``: list the bundled rigs, or validate and describe one (name or JSON path)."""

from __future__ import annotations

import argparse

from bimapper.cli.registry import command
from bimapper.rigs import bundled_rigs, load_rig


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("rig", nargs="?", help="bundled rig name or rig JSON path (docs/rigs.md)")


@command("rigs", "List bundled camera rigs, or check and describe one", _arguments)
def run(args: argparse.Namespace) -> int:
    if args.rig is None:
        for name in bundled_rigs():
            rig = load_rig(name)
            print(f"{name}: {len(rig)} cameras, {rig.image_size_hw[1]} x {rig.image_size_hw[0]} px")
        return 0
    rig = load_rig(args.rig)
    print(f"rig {rig.name}: {len(rig)} cameras, images {rig.image_size_hw[1]} x {rig.image_size_hw[0]} px (W x H)")
    print(f"{'camera':<18}{'yaw deg':>9}{'x m':>8}{'y m':>8}{'z m':>8}{'fx px':>10}{'fy px':>10}")
    for cam in rig.cameras:
        x, y, z = cam.ego_T_cam[:3, 3]
        print(
            f"{cam.name:<18}{cam.optical_axis_yaw_deg:>9.2f}{x:>8.3f}{y:>8.3f}{z:>8.3f}"
            f"{cam.intrinsics[0, 0]:>10.2f}{cam.intrinsics[1, 1]:>10.2f}"
        )
    return 0
