"""Map polylines as GeoJSON (``vectors.geojson`` beside ``bimapper predict``'s rasters).

A FeatureCollection of LineStrings (a closed outline is a LineString whose last point repeats its
first). Coordinates are **ego-frame metres** (x forward, y left, the BEV grid's frame; SPEC section
1), not WGS84 longitude / latitude: the collection says so in its ``frame`` member, and a GIS tool
should read it as a local projected plane. Each feature's properties: ``class`` (its name),
``channel``, ``score`` (the vectoriser's mean class probability), ``instance`` (1, 2, ... in the
file).
"""

from __future__ import annotations

import json
from pathlib import Path

from bimapper.data.classes import ClassSet
from bimapper.files import write_text_atomic
from bimapper.metrics.vector_ap import Polyline

__all__ = ["to_geojson", "write_geojson"]


def to_geojson(polylines: list[Polyline], classes: ClassSet) -> dict:
    features = [
        {
            "type": "Feature",
            "geometry": {
                "type": "LineString",
                "coordinates": [[round(float(x), 3), round(float(y), 3)] for x, y in p.points],
            },
            "properties": {
                "class": classes.names[p.cls],
                "channel": int(p.cls),
                "score": round(float(p.score), 4),
                "instance": i,
            },
        }
        for i, p in enumerate(polylines, 1)
    ]
    return {
        "type": "FeatureCollection",
        "frame": "ego (x forward, y left), metres; not WGS84",
        "features": features,
    }


def write_geojson(path: str | Path, polylines: list[Polyline], classes: ClassSet) -> Path:
    path = Path(path)
    write_text_atomic(path, json.dumps(to_geojson(polylines, classes)), "vector map")
    return path
