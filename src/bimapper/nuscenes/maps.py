"""The nuScenes map expansion as a :class:`~bimapper.maps.MapSource`.

Records are read once per map through the devkit's ``NuScenesMap`` (``extract_polygon`` /
``extract_line``) and indexed by one STRtree per layer, so the ground-truth code serves nuScenes
exactly as it serves the synthetic world.

A few official polygons are invalid (self-intersecting). The HDMapNet protocol, through the devkit
map explorer's ``_get_layer_polygon``, skips invalid ``road_segment`` / ``lane`` polygons and takes
crossing edges from each ``ped_crossing`` record's own exterior, valid or not. That is the default
(``invalid_polygons="skip"``); ``"repair"`` keeps the road polygons repaired with
``shapely.make_valid`` instead (polygonal parts). Crossings are always served as stored. Every
skipped, repaired or raw-served record is counted in :attr:`NuScenesMapSource.invalid` and logged.
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path

import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from bimapper.errors import ConfigError
from bimapper.maps import LAYERS, LINE_LAYERS, InMemoryMapSource
from bimapper.nuscenes.checks import check_map_expansion

__all__ = ["INVALID_POLYGON_MODES", "NuScenesMapSource", "nuscenes_map"]

INVALID_POLYGON_MODES = ("skip", "repair")
_RAW_LAYERS = ("ped_crossing",)  # HDMapNet takes the two longest edges of the record's own exterior
_log = logging.getLogger(__name__)


def _repaired(geom: BaseGeometry) -> BaseGeometry | None:
    fixed = shapely.make_valid(geom)
    parts = [g for g in getattr(fixed, "geoms", [fixed]) if isinstance(g, Polygon) and not g.is_empty]
    if not parts:
        return None
    return parts[0] if len(parts) == 1 else MultiPolygon(parts)


class NuScenesMapSource(InMemoryMapSource):
    """The map of one nuScenes location (``map_id`` = the log location, e.g. ``boston-seaport``).

    ``invalid`` maps each layer to the tokens of its invalid records (skipped, repaired or, for
    ``ped_crossing``, served as stored: see the module docstring).
    """

    def __init__(self, dataroot: str | Path, map_name: str, invalid_polygons: str = "skip") -> None:
        from nuscenes.map_expansion.map_api import NuScenesMap

        if invalid_polygons not in INVALID_POLYGON_MODES:
            raise ConfigError(
                f"data.nuscenes.invalid_polygons: '{invalid_polygons}' is not one of {', '.join(INVALID_POLYGON_MODES)}"
            )
        root = Path(dataroot)
        check_map_expansion(root, [map_name])
        nusc_map = NuScenesMap(dataroot=str(root), map_name=map_name)
        records: dict[str, list[BaseGeometry]] = {}
        self.invalid: dict[str, list[str]] = {}
        for layer in LAYERS:
            geoms = []
            for record in getattr(nusc_map, layer):
                if layer in LINE_LAYERS:
                    g = nusc_map.extract_line(record["line_token"])
                    g = g if len(g.coords) >= 2 and g.length > 0 else None
                else:
                    g = nusc_map.extract_polygon(record["polygon_token"])
                    if not g.is_valid:
                        self.invalid.setdefault(layer, []).append(record["token"])
                        if layer not in _RAW_LAYERS:
                            g = _repaired(g) if invalid_polygons == "repair" else None
                if g is not None and not g.is_empty:
                    geoms.append(g)
            records[layer] = geoms
        self.version = nusc_map.version
        self.invalid_polygons = invalid_polygons
        for layer, tokens in self.invalid.items():
            action = (
                "served as stored"
                if layer in _RAW_LAYERS
                else {"skip": "skipped", "repair": "repaired"}[invalid_polygons]
            )
            _log.warning(
                "map '%s': %d invalid %s polygon(s) %s (HDMapNet protocol; docs/ground_truth.md)",
                map_name,
                len(tokens),
                layer,
                action,
            )
        super().__init__(map_name, records, raw_layers=_RAW_LAYERS)


@functools.lru_cache(maxsize=4)
def nuscenes_map(dataroot: str, map_name: str, invalid_polygons: str = "skip") -> NuScenesMapSource:
    """The (per process, built once) map source of ``map_name`` under ``dataroot``."""
    return NuScenesMapSource(dataroot, map_name, invalid_polygons)
