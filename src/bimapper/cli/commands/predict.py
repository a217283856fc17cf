"""``bimapper predict``: a BEV map (PNG + NPY) from a user's own images and calibration JSON."""

from __future__ import annotations

import argparse

from bimapper.cli.registry import command


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", required=True)
    parser.add_argument("--images", nargs="+", required=True, help="one image per camera, in the rig's camera order")
    parser.add_argument("--calib", required=True, help="calibration JSON in the rig schema (docs/rigs.md)")
    parser.add_argument("--out", required=True, help="output folder")


@command("predict", "Predict a BEV map from your own images and calibration", _arguments)
def run(args: argparse.Namespace) -> int:
    from bimapper.engine.predict import Predictor
    from bimapper.rigs import load_rig

    prediction = Predictor.from_checkpoint(args.checkpoint).predict_files(args.images, load_rig(args.calib))
    paths = prediction.save(args.out)
    print(f"wrote {', '.join(map(str, paths))} (Y x X classes {list(prediction.classes.names)})")
    return 0
