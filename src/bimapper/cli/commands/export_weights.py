"""``bimapper export-weights``: a weights-only copy of a checkpoint, for sharing (eval / predict load it)."""

from __future__ import annotations

import argparse

from bimapper.cli.registry import command


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", required=True, help="a training checkpoint (e.g. checkpoints/best.ckpt)")
    parser.add_argument("--out", required=True, help="output file, e.g. bimapper-nuscenes.pt")


@command("export-weights", "Write a weights-only copy of a checkpoint (no optimiser state) for sharing", _arguments)
def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from bimapper.engine.module import export_weights

    out = export_weights(args.checkpoint, args.out)
    before, after = Path(args.checkpoint).stat().st_size, out.stat().st_size
    print(f"wrote {out} ({after / 1e6:.1f} MB, from {before / 1e6:.1f} MB): load it with eval / predict --checkpoint")
    return 0
