"""``bimapper predict``: a BEV map (PNG + NPY) from a user's own images and calibration JSON."""

from __future__ import annotations

import argparse

from bimapper.cli.registry import command


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", required=True)
    parser.add_argument("--images", nargs="+", help="one image per camera, in the rig's camera order")
    parser.add_argument("--calib", help="calibration JSON in the rig schema (docs/rigs.md)")
    parser.add_argument(
        "--scene",
        type=int,
        help="instead of --images / --calib: every frame of this scene of --split of the checkpoint's dataset "
        "(synthetic or nuScenes), one map per frame in OUT/frame_<k>/, a temporal model's memory carried",
    )
    parser.add_argument(
        "--sequence",
        help="instead of --images / --calib: a recorded drive of your own (a JSON file naming the calibration "
        "and, per frame, the images, global_T_ego and timestamp; docs/training.md), one map per frame in "
        "OUT/frame_<k>/, a temporal model's memory carried",
    )
    parser.add_argument("--split", default="val", choices=["train", "val", "test"], help="for --scene")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument(
        "--slots",
        help="camera-slot map for a rig whose cameras differ from the checkpoint's: SLOT=CAMERA,... or a JSON "
        "file {SLOT: CAMERA}; repeats allowed (docs/ROBUSTNESS.md)",
    )


@command("predict", "Predict a BEV map from your own images and calibration", _arguments)
def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from bimapper.deploy import parse_slot_map
    from bimapper.engine.predict import Predictor
    from bimapper.errors import ConfigError
    from bimapper.rigs import load_rig

    given = [
        n
        for n, v in (
            ("--images/--calib", args.images or args.calib),
            ("--scene", args.scene),
            ("--sequence", args.sequence),
        )
        if v is not None
    ]
    if len(given) != 1:
        raise ConfigError(f"predict: give one of --images and --calib, --scene or --sequence (got {given or 'none'})")
    slots = parse_slot_map(args.slots) if args.slots else None
    if args.sequence is not None:
        from bimapper.deploy.sequence import load_sequence

        drive = load_sequence(args.sequence)  # checked (every image there) before the checkpoint loads
    predictor = Predictor.from_checkpoint(args.checkpoint)
    if args.scene is not None or args.sequence is not None:
        frames = (
            predictor.stream_scene(args.split, args.scene)
            if args.scene is not None
            else predictor.stream_drive(drive, slots)
        )
        written = 0
        for frame, prediction in frames:
            prediction.save(Path(args.out) / f"frame_{frame:03d}")
            written += 1
        what = f"{args.split} scene {args.scene}" if args.scene is not None else args.sequence
        print(f"wrote {written} frames of {what} to {args.out}/frame_<k>/")
        return 0
    if not args.images or not args.calib:
        raise ConfigError("predict: --images and --calib go together")
    prediction = predictor.predict_files(args.images, load_rig(args.calib), slots)
    paths = prediction.save(args.out)
    print(f"wrote {', '.join(map(str, paths))} (Y x X classes {list(prediction.classes.names)})")
    return 0
