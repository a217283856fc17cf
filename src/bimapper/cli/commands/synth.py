"""``bimapper synth``: render a synthetic-world split to disk (resumable, with a progress bar)."""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from tqdm import tqdm

from bimapper import __version__
from bimapper.cli.app import command
from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.config import Config, save_config, to_data
from bimapper.errors import ConfigError
from bimapper.rigs import load_rig
from bimapper.synthetic.dataset import render_sample, sample_dir, synthetic_map, write_sample
from bimapper.synthetic.town import town_map_id


def _size(text: str) -> list[int]:
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size: expected HxW, e.g. 128x352, got '{text}'") from None
    return [h, w]


def _arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--rig", help="bundled rig name or rig JSON (default: data.rig)")
    parser.add_argument("--split", default="train", choices=["train", "val", "test"])
    parser.add_argument("--towns", type=int, help="towns in this split (default: data.synthetic.towns)")
    parser.add_argument("--scenes", type=int, help="scenes (default: data.synthetic.scenes)")
    parser.add_argument("--frames", type=int, help="frames per scene (default: data.synthetic.frames)")
    parser.add_argument("--size", type=_size, help="image size HxW (default: data.image_size_hw)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--workers", type=int, default=1, help="worker processes")


def _render_one(args: tuple[Config, str, int, int, str]) -> None:
    cfg, split, scene, frame, out = args
    write_sample(out, render_sample(cfg, split, scene, frame))


def _apply(cfg: Config, args: argparse.Namespace) -> Config:
    overrides = list(args.overrides)
    if args.rig:
        overrides.append(f"data.rig={args.rig}")
    if args.towns:
        overrides.append(f"data.synthetic.towns.{args.split}={args.towns}")
    if args.scenes:
        overrides.append(f"data.synthetic.scenes.{args.split}={args.scenes}")
    if args.frames:
        overrides.append(f"data.synthetic.frames={args.frames}")
    if args.size:
        overrides.append(f"data.image_size_hw=[{args.size[0]}, {args.size[1]}]")
    args.overrides = overrides
    return config_from_args(args)


@command("synth", "Render a synthetic-world split to disk (lossless PNG + JSON), resumable", _arguments)
def run(args: argparse.Namespace) -> int:
    cfg = _apply(config_from_args(args), args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    info_path = out / "dataset.json"
    info = {
        "bimapper": __version__,
        "seed": cfg.seed,
        "rig": load_rig(cfg.data.rig).to_dict(),
        "image_size_hw": list(cfg.data.image_size_hw),
        "synthetic": to_data(cfg.data.synthetic),
    }
    if info_path.is_file():
        old = json.loads(info_path.read_text())
        for key in ("seed", "rig", "image_size_hw"):
            if old.get(key) != info[key]:
                raise ConfigError(f"{out}: already holds a dataset with another {key}; use a new --out folder")
    info_path.write_text(json.dumps(info, indent=1))
    save_config(cfg, out)
    split = args.split
    rendered, skipped = render_split(cfg, split, out, args.workers)
    print(f"{split}: {rendered} samples rendered, {skipped} already there, in {out}")
    return 0


def render_split(cfg: Config, split: str, out: Path, workers: int = 1) -> tuple[int, int]:
    """Render ``split`` of ``cfg``'s synthetic world into ``out`` (maps + samples); skips finished samples.
    Returns (rendered, skipped)."""
    scenes, frames = cfg.data.synthetic.scenes[split], cfg.data.synthetic.frames
    (out / "maps").mkdir(parents=True, exist_ok=True)
    for t in range(min(cfg.data.synthetic.towns[split], scenes)):
        map_id = town_map_id(cfg.seed, split, t)
        source = synthetic_map(map_id)
        layers = {layer: [g.wkt for g in source.geometries(layer)] for layer in source.layers}
        (out / "maps" / f"{map_id}.json").write_text(json.dumps(layers))
    todo = [
        (cfg, split, s, f, str(out))
        for s in range(scenes)
        for f in range(frames)
        if not (sample_dir(out, split, s, f) / "sample.json").is_file()
    ]
    skipped = scenes * frames - len(todo)
    with tqdm(total=len(todo), desc=f"synth {split}", unit="sample") as bar:
        if workers > 1:
            with ProcessPoolExecutor(workers) as pool:
                for _ in pool.map(_render_one, todo, chunksize=4):
                    bar.update()
        else:
            for job in todo:
                _render_one(job)
                bar.update()
    return len(todo), skipped
