"""``bimapper prepare-gt``: compute and cache the map ground truth of a dataset split."""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

from tqdm import tqdm

from bimapper.cli.app import command
from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.config import Config, config_to_yaml, save_config
from bimapper.engine.data import base_dataset
from bimapper.errors import ConfigError
from bimapper.gt.provider import GTProvider


def _arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--split", default="train", choices=["train", "val", "test"])
    parser.add_argument("--out", help="cache folder (default: gt.cache)")
    parser.add_argument("--workers", type=int, default=1, help="worker processes")


_DATASETS: dict[str, object] = {}


def _dataset(cfg: Config, split: str):
    """The split's dataset, built once per process (a devkit dataset takes seconds to index)."""
    key = f"{split}\n{config_to_yaml(cfg)}"
    if key not in _DATASETS:
        _DATASETS[key] = base_dataset(cfg, split)
    return _DATASETS[key]


def prepare_samples(job: tuple[Config, str, range]) -> tuple[int, int]:
    """Compute and store the targets of samples ``indices`` of ``split``; returns (computed, skipped)."""
    cfg, split, indices = job
    ds, provider = _dataset(cfg, split), GTProvider(cfg)
    done = skipped = 0
    for i in indices:
        sample = ds.sample_geometry(i)
        path = provider.path(provider.key(sample))
        if path.is_file():
            skipped += 1
            continue
        provider.store(path, provider.compute(sample))
        done += 1
    return done, skipped


def prepare_split(cfg: Config, split: str, workers: int = 1) -> tuple[int, int]:
    """Compute and cache the targets of every sample of ``split`` (progress bar, optional worker
    processes); returns (computed, skipped)."""
    n = len(_dataset(cfg, split))
    chunks = [range(i, min(i + 8, n)) for i in range(0, n, 8)]
    done = skipped = 0
    with tqdm(total=n, desc=f"gt {split}", unit="sample") as bar:
        if workers > 1:
            with ProcessPoolExecutor(workers) as pool:
                results = pool.map(prepare_samples, [(cfg, split, c) for c in chunks])
                for d, s in results:
                    done, skipped = done + d, skipped + s
                    bar.update(d + s)
        else:
            for c in chunks:
                d, s = prepare_samples((cfg, split, c))
                done, skipped = done + d, skipped + s
                bar.update(d + s)
    return done, skipped


@command("prepare-gt", "Compute and cache the map ground truth (BEV + camera planes) of a split", _arguments)
def run(args: argparse.Namespace) -> int:
    if args.out:
        args.overrides = [*args.overrides, f"gt.cache={args.out}"]
    cfg = config_from_args(args)
    if cfg.data.dataset == "cam2bev":
        raise ConfigError(
            "data.dataset: Cam2BEV brings its own BEV labels (decoded per sample); there is no map "
            "ground truth to prepare"
        )
    if cfg.gt.cache is None:
        raise ConfigError("gt.cache: set a cache folder (--out DIR or --set gt.cache=DIR)")
    save_config(cfg, cfg.gt.cache)
    done, skipped = prepare_split(cfg, args.split, args.workers)
    print(f"{args.split}: ground truth of {done} samples computed, {skipped} already cached, in {cfg.gt.cache}")
    return 0
