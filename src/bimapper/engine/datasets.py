"""The dataset registry: each dataset's class, its map source, and the evaluation protocol of its labels.

The one place that knows every adapter (``synthetic``, ``nuscenes``, ``cam2bev``); the engine, the
ground-truth preparation and the pictures look datasets up here instead of branching on
``data.dataset``. Adapters are imported when a dataset is opened, so listing the registry needs
no devkit.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from bimapper.config import Config
from bimapper.data.classes import CLASS_SETS, get_class_set
from bimapper.data.protocol import BEVDataset
from bimapper.errors import ConfigError
from bimapper.gt.provider import GTProvider
from bimapper.maps import MapSource
from bimapper.registry import Registry

__all__ = ["DATASETS", "DatasetSpec", "check_dataset", "dataset_spec", "gt_provider", "open_dataset"]


@dataclass(frozen=True)
class DatasetSpec:
    """A registered dataset.

    ``open(cfg, split)`` builds the split (a :class:`~bimapper.data.protocol.BEVDataset`);
    ``map_lookup(cfg)`` gives the ``map_id -> MapSource`` function its map ground truth is drawn
    from, or is None where the dataset brings its own labels (``provides_targets``); ``protocol`` names
    the evaluation protocol of its labels (``hdmapnet`` or ``cam2bev``, as the class sets do);
    ``map_settings(cfg)`` the settings that change what its map sources serve (they enter the GT
    cache key); ``check(cfg, split)`` the cheap checks a training runs before it writes anything
    (a render cache of other settings, say).
    """

    name: str
    open: Callable[[Config, str], BEVDataset]
    map_lookup: Callable[[Config], Callable[[str], MapSource]] | None
    protocol: str
    map_settings: Callable[[Config], dict] = lambda cfg: {}
    check: Callable[[Config, str], None] = lambda cfg, split: None  # cheap checks before a run writes anything

    @property
    def provides_targets(self) -> bool:
        return self.map_lookup is None


DATASETS: Registry[DatasetSpec] = Registry("dataset")


def _synthetic(cfg: Config, split: str) -> BEVDataset:
    from bimapper.synthetic.dataset import SyntheticDataset

    return SyntheticDataset(cfg, split)


def _synthetic_maps(cfg: Config) -> Callable[[str], MapSource]:
    from bimapper.synthetic.dataset import synthetic_map

    return synthetic_map


def _synthetic_check(cfg: Config, split: str) -> None:
    from bimapper.synthetic.cache_info import check_cache

    if cfg.data.synthetic.cache:
        check_cache(cfg, split, Path(cfg.data.synthetic.cache))


def _nuscenes(cfg: Config, split: str) -> BEVDataset:
    from bimapper.nuscenes.dataset import NuScenesDataset

    return NuScenesDataset(cfg, split)


def _nuscenes_maps(cfg: Config) -> Callable[[str], MapSource]:
    from bimapper.nuscenes.checks import check_dataroot
    from bimapper.nuscenes.maps import nuscenes_map

    root = str(check_dataroot(cfg.data.root, cfg.data.nuscenes.version))
    return functools.partial(nuscenes_map, root, invalid_polygons=cfg.data.nuscenes.invalid_polygons)


def _nuscenes_map_settings(cfg: Config) -> dict:
    return {"invalid_polygons": cfg.data.nuscenes.invalid_polygons}


def _cam2bev(cfg: Config, split: str) -> BEVDataset:
    from bimapper.cam2bev.dataset import Cam2BEVDataset

    return Cam2BEVDataset(cfg, split)


DATASETS.register(
    "synthetic", DatasetSpec("synthetic", _synthetic, _synthetic_maps, "hdmapnet", check=_synthetic_check)
)
DATASETS.register("nuscenes", DatasetSpec("nuscenes", _nuscenes, _nuscenes_maps, "hdmapnet", _nuscenes_map_settings))
DATASETS.register("cam2bev", DatasetSpec("cam2bev", _cam2bev, None, "cam2bev"))


def dataset_spec(cfg: Config) -> DatasetSpec:
    """The registered dataset ``cfg.data.dataset`` (ConfigError naming the key and the known names); a
    class set of another protocol than the dataset's labels is refused here, for every dataset."""
    try:
        spec = DATASETS.get(cfg.data.dataset)
    except ConfigError as exc:
        raise ConfigError(f"data.dataset: {exc}") from None
    classes = get_class_set(cfg.data.classes)
    if classes.protocol != spec.protocol:
        fitting = [n for n in CLASS_SETS if CLASS_SETS.get(n).protocol == spec.protocol]
        raise ConfigError(
            f"data.classes: '{classes.name}' is a {classes.protocol} class set; dataset '{spec.name}' has "
            f"{spec.protocol} labels ({', '.join(fitting)})"
        )
    return spec


def check_dataset(cfg: Config, splits: tuple[str, ...] = ("train", "val")) -> None:
    """The dataset's cheap checks of ``splits`` (see :class:`DatasetSpec`), before a run writes anything."""
    spec = dataset_spec(cfg)
    for split in splits:
        spec.check(cfg, split)


def open_dataset(cfg: Config, split: str) -> BEVDataset:
    """The configured dataset's ``split`` without targets."""
    return dataset_spec(cfg).open(cfg, split)


def gt_provider(cfg: Config) -> GTProvider | None:
    """The map ground truth of the configured dataset, or None where the dataset brings its own labels."""
    spec = dataset_spec(cfg)
    return None if spec.map_lookup is None else GTProvider(cfg, spec.map_lookup(cfg), spec.map_settings(cfg))
