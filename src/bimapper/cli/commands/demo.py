"""``bimapper demo``: the main job on the embedded default.

Until the training engine exists, it shows what is available: the resolved
default configuration, the grids the model will use, the rig's camera-plane coverage (printed and
drawn), a rendered synthetic-world sample, and it writes the resolved config and the pictures to
``--out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from bimapper import __version__
from bimapper.cli.app import COMMANDS, command
from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.config import save_config
from bimapper.data import get_class_set
from bimapper.rigs import load_rig
from bimapper.viz.footprints import camplane_coverage, plot_camplane_footprints


def _arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--out", default="runs/demo", help="output folder (default: runs/demo)")


@command("demo", "Run the main job on the embedded default (currently: show the set-up)", _arguments)
def run(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)
    out = Path(args.out)
    rig = load_rig(cfg.data.rig).resized(cfg.data.image_size_hw)
    bev = cfg.grid.build()
    ipm, asl = cfg.camplane.ipm_grid(), cfg.camplane.asl_grid()
    classes = get_class_set(cfg.data.classes)
    print(f"bimapper {__version__} - config '{cfg.name}'")
    print(f"  dataset      {cfg.data.dataset}, classes {list(classes.names)}")
    print(
        f"  rig          {rig.name}: {len(rig)} cameras, model input {rig.image_size_hw[1]} x {rig.image_size_hw[0]} px"
    )
    print(
        f"  BEV grid     {bev.shape[0]} x {bev.shape[1]} cells (Y x X) at {bev.res[0]:g} x {bev.res[1]:g} m, "
        f"x {bev.xbound[:2]}, y {bev.ybound[:2]}"
    )
    print(f"  model grids  intermediate {bev.scaled(2).shape}, GV MLP {bev.scaled(4).shape}")
    print(
        f"  camera plane y_c = {ipm.height:g} m, x_c {ipm.xbound}, z_c {ipm.zbound}: IPM {ipm.shape}, ASL {asl.shape}"
    )
    xy, seen = camplane_coverage(rig, asl)
    print("  camera-plane cells seen by each camera (ASL grid) and their ego footprint:")
    for i, cam in enumerate(rig.cameras):
        pts = xy[i][seen[i]]
        span = (
            f"x [{pts[:, 0].min():6.1f}, {pts[:, 0].max():6.1f}] y [{pts[:, 1].min():6.1f}, {pts[:, 1].max():6.1f}] m"
            if len(pts)
            else "none"
        )
        print(f"    {cam.name:<18}{seen[i].float().mean():6.1%}  {span}")
    config_path = save_config(cfg, out)
    picture = plot_camplane_footprints(rig, bev, ipm.with_shape((64, 176)), out / "camera_planes.png")
    sample_picture = _synthetic_sample(cfg, out / "synthetic_sample.png")
    print(f"wrote {config_path}, {picture} and {sample_picture}")
    available = ", ".join(n for n in COMMANDS if n != "demo")
    print(f"commands available now: {available}. The synthetic end-to-end run (render, train, evaluate)")
    print("replaces this overview once the training engine is in.")
    return 0


def _synthetic_sample(cfg, path: Path) -> Path:
    """Render the first validation sample of the synthetic world and draw it."""
    from bimapper.synthetic.dataset import SyntheticDataset, _town
    from bimapper.viz.synthetic import plot_synthetic_sample

    sample = SyntheticDataset(cfg, "val")[0]
    return plot_synthetic_sample(sample, _town(cfg.seed, "val", 0), path)
