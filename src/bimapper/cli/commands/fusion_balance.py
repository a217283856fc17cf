"""``bimapper fusion-balance``: how much each stream weighs at a two-stream checkpoint's fusion input
(feature RMS, and the mIoU with either stream's features zeroed)."""

from __future__ import annotations

import argparse

from bimapper.cli.commands.common import add_set_argument
from bimapper.cli.registry import command


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", required=True, nargs="+", help="one or more two-stream checkpoints")
    parser.add_argument("--split", default="val", help="split to read (default val: held-out towns)")
    parser.add_argument(
        "--samples", type=int, default=0, help="samples per checkpoint, spread over the split (default 0: all)"
    )
    parser.add_argument("--batch-size", type=int, default=4)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", help="also write the rows as JSON here")
    add_set_argument(parser, "override the checkpoints' config, e.g. data.root=... (repeatable)")


@command(
    "fusion-balance",
    "GV vs LV at the fusion input of two-stream checkpoints: feature size, mIoU with either stream zeroed",
    _arguments,
)
def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from bimapper.config import with_overrides
    from bimapper.engine.balance import fusion_balance
    from bimapper.engine.predict import Predictor
    from bimapper.errors import ConfigError

    if args.samples < 0 or args.batch_size < 1:
        raise ConfigError(f"--samples must be >= 0 and --batch-size >= 1, got {args.samples} / {args.batch_size}")
    rows = []
    print(
        "| checkpoint | GV | fusion | GV w | LV w | GV RMS | LV RMS | weighted GV/LV | cosine "
        "| mIoU | without GV | without LV |"
    )
    print("|---" * 12 + "|")
    for path in args.checkpoint:
        predictor = Predictor.from_checkpoint(path, args.device)
        r = fusion_balance(
            predictor, with_overrides(predictor.cfg, args.overrides), args.split, args.samples or None, args.batch_size
        )
        rows.append({"checkpoint": str(path), **r})
        print(
            f"| {path} | {r['gv_kind']} | {r['fusion']} | {r['gv_weight']:g} | {r['lv_weight']:g} | "
            f"{r['gv_rms']:.3f} | {r['lv_rms']:.3f} | {r['weighted_ratio']:.2f} | {r['cosine']:.3f} | "
            f"{100 * r['miou']:.1f} | {100 * r['miou_without_gv']:.1f} | {100 * r['miou_without_lv']:.1f} |",
            flush=True,
        )
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(rows, indent=2))
        print(f"wrote {args.out}")
    return 0
