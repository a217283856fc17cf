"""The map source interface (SPEC section 3) and an in-memory implementation.

A map source serves vector map records in the nuScenes map-expansion layer vocabulary, in the
map's global frame (metres). ``query(layer, box)`` returns the records that intersect ``box``
*unclipped*, found through a spatial index. Ground-truth code depends on this interface only, so
the synthetic world and the nuScenes devkit map plug in unchanged. Every implementation must pass
the contract suite in :mod:`bimapper.maps.contract`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry
from shapely.strtree import STRtree

from bimapper.errors import MapSourceError

__all__ = [
    "POLYGON_LAYERS",
    "LINE_LAYERS",
    "LAYERS",
    "REQUIRED_LAYERS",
    "MapSource",
    "InMemoryMapSource",
]

POLYGON_LAYERS = ("road_segment", "lane", "ped_crossing", "walkway")
LINE_LAYERS = ("road_divider", "lane_divider")
LAYERS = POLYGON_LAYERS + LINE_LAYERS
REQUIRED_LAYERS = ("road_segment", "lane", "ped_crossing", "road_divider", "lane_divider")
_POLYGON_TYPES = ("Polygon", "MultiPolygon")
_LINE_TYPES = ("LineString", "MultiLineString")


class MapSource(ABC):
    """Vector map records of one map, in its global frame (metres, x east / y north for nuScenes)."""

    @property
    @abstractmethod
    def map_id(self) -> str:
        """Stable identifier of the map (what samples carry in ``meta['map_id']``)."""

    @property
    @abstractmethod
    def layers(self) -> tuple[str, ...]:
        """Layers this source serves: all of :data:`REQUIRED_LAYERS`, optionally ``walkway``."""

    @property
    @abstractmethod
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of all records, global frame."""

    @property
    def raw_layers(self) -> tuple[str, ...]:
        """Layers whose invalid records are served as the map stores them (not repaired, not skipped);
        every other layer serves only valid records. Empty unless a source says otherwise."""
        return ()

    @abstractmethod
    def geometries(self, layer: str) -> list[BaseGeometry]:
        """Every record of ``layer``, in a fixed order (for per-map precomputation and checks)."""

    @abstractmethod
    def query(self, layer: str, box: BaseGeometry) -> list[BaseGeometry]:
        """Records of ``layer`` that intersect ``box`` (a polygon, global frame), unclipped.

        Order follows :meth:`geometries`. Raises ``MapSourceError`` for a layer the source does not
        serve or a box that is not a non-empty polygon.
        """

    def _check_query(self, layer: str, box: BaseGeometry) -> None:
        """Shared argument checks for implementations of :meth:`query`."""
        if layer not in self.layers:
            raise MapSourceError(f"map '{self.map_id}': no layer '{layer}'; layers: {', '.join(self.layers)}")
        if not isinstance(box, BaseGeometry) or box.geom_type not in _POLYGON_TYPES or box.is_empty:
            raise MapSourceError(
                f"map '{self.map_id}': query box must be a non-empty shapely Polygon, got {type(box).__name__}"
            )


class InMemoryMapSource(MapSource):
    """A map source over a dict ``{layer: [geometries]}``, with one STRtree per layer.

    Polygon layers take Polygon/MultiPolygon records, line layers LineString/MultiLineString;
    anything else (or an invalid or empty record) is a ``MapSourceError`` naming layer and index.
    Layers named in ``raw_layers`` also take invalid polygons and serve them as given (the HDMapNet
    protocol takes a crossing's edges from the record's own exterior); such a record is indexed by
    its ``shapely.make_valid`` shape, so queries stay exact.
    """

    def __init__(
        self, map_id: str, records: Mapping[str, Sequence[BaseGeometry]], raw_layers: Sequence[str] = ()
    ) -> None:
        if not isinstance(map_id, str) or not map_id:
            raise MapSourceError("map_id must be a non-empty string")
        unknown = sorted(set(records) - set(LAYERS))
        if unknown:
            raise MapSourceError(f"map '{map_id}': unknown layer(s) {unknown}; vocabulary: {', '.join(LAYERS)}")
        missing = [layer for layer in REQUIRED_LAYERS if layer not in records]
        if missing:
            raise MapSourceError(f"map '{map_id}': missing layer(s) {missing} (give an empty list for none)")
        bad_raw = sorted(set(raw_layers) - set(POLYGON_LAYERS))
        if bad_raw:
            raise MapSourceError(f"map '{map_id}': raw_layers {bad_raw} are not polygon layers ({POLYGON_LAYERS})")
        self._map_id = map_id
        self._raw_layers = tuple(layer for layer in LAYERS if layer in raw_layers)
        self._records: dict[str, list[BaseGeometry]] = {}
        self._trees: dict[str, STRtree] = {}
        for layer, geoms in records.items():
            allowed = _POLYGON_TYPES if layer in POLYGON_LAYERS else _LINE_TYPES
            for i, g in enumerate(geoms):
                if not isinstance(g, BaseGeometry) or g.geom_type not in allowed:
                    raise MapSourceError(
                        f"map '{map_id}': {layer}[{i}] must be one of {allowed}, "
                        f"got {getattr(g, 'geom_type', type(g).__name__)}"
                    )
                if g.is_empty or (not g.is_valid and layer not in self._raw_layers):
                    raise MapSourceError(
                        f"map '{map_id}': {layer}[{i}] is empty or invalid ({shapely.is_valid_reason(g)})"
                    )
            self._records[layer] = list(geoms)
            indexed = [g if g.is_valid else shapely.make_valid(g) for g in self._records[layer]]
            self._trees[layer] = STRtree(indexed)
        all_geoms = [g for geoms in self._records.values() for g in geoms]
        if not all_geoms:
            raise MapSourceError(f"map '{map_id}': no records at all")
        self._bounds = tuple(float(v) for v in shapely.total_bounds(np.array(all_geoms, dtype=object)))

    @property
    def map_id(self) -> str:
        return self._map_id

    @property
    def layers(self) -> tuple[str, ...]:
        return tuple(layer for layer in LAYERS if layer in self._records)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return self._bounds

    @property
    def raw_layers(self) -> tuple[str, ...]:
        return self._raw_layers

    def geometries(self, layer: str) -> list[BaseGeometry]:
        if layer not in self._records:
            raise MapSourceError(f"map '{self.map_id}': no layer '{layer}'; layers: {', '.join(self.layers)}")
        return list(self._records[layer])

    def query(self, layer: str, box: BaseGeometry) -> list[BaseGeometry]:
        self._check_query(layer, box)
        hits = self._trees[layer].query(box, predicate="intersects")
        return [self._records[layer][i] for i in np.sort(hits)]
