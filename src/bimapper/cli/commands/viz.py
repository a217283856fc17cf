"""``bimapper viz``: pictures of samples, their ground truth, predictions and the rig's camera planes."""

from __future__ import annotations

import argparse

from bimapper.cli.app import command
from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.errors import ConfigError
from bimapper.synthetic.dataset import SyntheticDataset, _town
from bimapper.viz.synthetic import plot_synthetic_sample


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "what",
        choices=["synthetic", "gt", "prediction", "camera-planes"],
        help="a synthetic sample, its ground truth, a checkpoint's prediction for it, or the rig's camera planes",
    )
    parser.add_argument("--checkpoint", help="for 'prediction': the checkpoint (its config is used)")
    add_config_arguments(parser)
    parser.add_argument("--split", default="train", choices=["train", "val", "test"])
    parser.add_argument("--index", type=int, default=0, help="sample index in the split")
    parser.add_argument("--out", required=True, help="PNG file to write")


@command(
    "viz",
    "Draw a sample (cameras + top-down view) or its ground truth (vectors in the cameras, BEV, planes)",
    _arguments,
)
def run(args: argparse.Namespace) -> int:
    if args.what == "prediction":
        return _prediction(args)
    cfg = config_from_args(args)
    if args.what == "camera-planes":
        from bimapper.rigs import load_rig
        from bimapper.viz.footprints import plot_camplane_footprints

        rig = load_rig(cfg.data.rig).resized(cfg.data.image_size_hw)
        path = plot_camplane_footprints(rig, cfg.grid.build(), cfg.camplane.ipm_grid().with_shape((64, 176)), args.out)
        print(f"wrote {path}")
        return 0
    if args.what == "gt":
        from bimapper.data.classes import get_class_set
        from bimapper.engine.data import base_dataset
        from bimapper.gt.provider import GTProvider
        from bimapper.viz.gt import plot_gt

        ds = base_dataset(cfg, args.split)
        sample, vectors = ds[args.index], []
        if not getattr(ds, "provides_targets", False):  # map ground truth: also draw the vectors
            provider = GTProvider(cfg)
            sample, vectors = provider.attach(sample), provider.vectors(sample)
        classes = get_class_set(cfg.data.classes)
        path = plot_gt(sample, vectors, classes, cfg.grid.build(), cfg.camplane.asl_grid(), args.out)
        print(f"wrote {path}")
        return 0
    if cfg.data.dataset != "synthetic":
        raise ConfigError(f"data.dataset: 'viz synthetic' draws the synthetic world, not '{cfg.data.dataset}'")
    ds = SyntheticDataset(cfg, args.split)
    sample = ds[args.index]
    scene, _ = ds.index(args.index)
    town = _town(cfg.seed, args.split, scene % cfg.data.synthetic.towns[args.split])
    print(f"wrote {plot_synthetic_sample(sample, town, args.out)}")
    return 0


def _prediction(args: argparse.Namespace) -> int:
    import torch

    from bimapper.config import with_overrides
    from bimapper.data.batch import collate
    from bimapper.data.classes import get_class_set
    from bimapper.engine import make_dataset
    from bimapper.engine.module import BiMapperTask
    from bimapper.errors import ConfigError
    from bimapper.viz.panels import plot_prediction

    if not args.checkpoint:
        raise ConfigError("--checkpoint: required for 'viz prediction'")
    task = BiMapperTask.from_checkpoint(args.checkpoint)
    cfg = with_overrides(task.cfg, args.overrides)
    batch = collate([make_dataset(cfg, args.split)[args.index]])
    task.model.eval()
    with torch.no_grad():
        out = task.model(batch)
    path = plot_prediction(
        batch, out, get_class_set(cfg.data.classes), cfg.grid.build(), cfg.camplane.ipm_grid(), args.out
    )
    print(f"wrote {path}")
    return 0
