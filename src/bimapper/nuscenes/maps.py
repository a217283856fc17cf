"""The nuScenes map expansion as a :class:`~bimapper.maps.MapSource`.

Records are read once per map through the devkit's ``NuScenesMap`` (``extract_polygon`` /
``extract_line``) and indexed by one STRtree per layer, so the ground-truth code serves nuScenes
exactly as it serves the synthetic world. A few official polygons are self-intersecting; they are
repaired with ``shapely.make_valid`` (polygonal parts kept), a no-op for valid records.
"""

from __future__ import annotations

import functools
from pathlib import Path

import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from bimapper.maps import LAYERS, LINE_LAYERS, InMemoryMapSource
from bimapper.nuscenes.checks import check_map_expansion

__all__ = ["NuScenesMapSource", "nuscenes_map"]


def _polygonal(geom: BaseGeometry) -> BaseGeometry | None:
    if geom.is_valid:
        return geom
    fixed = shapely.make_valid(geom)
    parts = [g for g in getattr(fixed, "geoms", [fixed]) if isinstance(g, Polygon) and not g.is_empty]
    if not parts:
        return None
    return parts[0] if len(parts) == 1 else MultiPolygon(parts)


class NuScenesMapSource(InMemoryMapSource):
    """The map of one nuScenes location (``map_id`` = the log location, e.g. ``boston-seaport``)."""

    def __init__(self, dataroot: str | Path, map_name: str) -> None:
        from nuscenes.map_expansion.map_api import NuScenesMap

        root = Path(dataroot)
        check_map_expansion(root, [map_name])
        nusc_map = NuScenesMap(dataroot=str(root), map_name=map_name)
        records: dict[str, list[BaseGeometry]] = {}
        for layer in LAYERS:
            geoms = []
            for record in getattr(nusc_map, layer):
                if layer in LINE_LAYERS:
                    g = nusc_map.extract_line(record["line_token"])
                    g = g if len(g.coords) >= 2 and g.length > 0 else None
                else:
                    g = _polygonal(nusc_map.extract_polygon(record["polygon_token"]))
                if g is not None and not g.is_empty:
                    geoms.append(g)
            records[layer] = geoms
        self.version = nusc_map.version
        super().__init__(map_name, records)


@functools.lru_cache(maxsize=4)
def nuscenes_map(dataroot: str, map_name: str) -> NuScenesMapSource:
    """The (per process, built once) map source of ``map_name`` under ``dataroot``."""
    return NuScenesMapSource(dataroot, map_name)
