"""Maps: the map source interface shared by the synthetic world and the nuScenes devkit map."""

from bimapper.maps.source import (
    LAYERS,
    LINE_LAYERS,
    POLYGON_LAYERS,
    REQUIRED_LAYERS,
    InMemoryMapSource,
    MapSource,
)

__all__ = ["LAYERS", "LINE_LAYERS", "POLYGON_LAYERS", "REQUIRED_LAYERS", "InMemoryMapSource", "MapSource"]
