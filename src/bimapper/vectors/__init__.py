"""Map vectors from BEV predictions: the vectoriser (any segmentation to polylines), HDMapNet's
instance and direction heads' post-processing, and their outputs.

:func:`predicted_polylines` is the one entry every consumer calls (eval, predict, pictures, ONNX):
with the heads' outputs it uses :func:`vectorize_instances`, otherwise :func:`vectorize`.
"""

from __future__ import annotations

import numpy as np

from bimapper.config import VectorHeadConfig
from bimapper.data.classes import ClassSet
from bimapper.geometry import BEVGrid
from bimapper.metrics.vector_ap import Polyline
from bimapper.vectors.instances import vectorize_instances
from bimapper.vectors.raster import POLYGON_CLASSES, vectorize

__all__ = ["POLYGON_CLASSES", "HEAD_KEYS", "predicted_polylines", "vector_source", "vectorize", "vectorize_instances"]

HEAD_KEYS = ("embedding", "direction_logits")


def vector_source(heads: dict | None) -> str:
    """Which path made the polylines: ``heads`` or ``vectoriser`` (written beside every vector metric)."""
    return "heads" if heads and all(k in heads for k in HEAD_KEYS) else "vectoriser"


def predicted_polylines(
    probs: np.ndarray,
    grid: BEVGrid,
    classes: ClassSet,
    heads: dict[str, np.ndarray] | None = None,
    cfg: VectorHeadConfig | None = None,
    crossings: str = "edges",
) -> list[Polyline]:
    """Polylines of one sample (ego frame, metres): ``probs (C, Y, X)`` and, from a model with the vector
    heads, ``heads = {"embedding": (E, Y, X), "direction_logits": (D + 1, Y, X)}``. With
    ``crossings="outline"`` crossings are the vectoriser's closed outlines on either path."""
    if vector_source(heads) == "vectoriser":
        return vectorize(probs, grid, classes, crossings=crossings)
    lines = vectorize_instances(
        probs, heads["embedding"], heads["direction_logits"], grid, classes, cfg or VectorHeadConfig()
    )
    if crossings == "outline":
        keep = {classes.index(n) for n in POLYGON_CLASSES if n in classes.names}
        lines = [p for p in lines if p.cls not in keep]
        lines += [p for p in vectorize(probs, grid, classes, crossings="outline") if p.cls in keep]
    return lines
