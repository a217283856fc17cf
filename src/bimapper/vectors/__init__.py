"""Map vectors from BEV predictions: the vectoriser (any segmentation to polylines) and their outputs."""

from bimapper.vectors.raster import POLYGON_CLASSES, vectorize

__all__ = ["POLYGON_CLASSES", "vectorize"]
