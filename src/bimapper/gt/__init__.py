"""Map ground truth: the HDMapNet BEV protocol, camera-plane ASL targets, the provider and its cache
(docs/ground_truth.md)."""

from bimapper.gt.camplane import camplane_gt, reference_camplane_gt
from bimapper.gt.provider import GT_VERSION, GTProvider, WithGT
from bimapper.gt.raster import one_hot, rasterise
from bimapper.gt.vectors import MapVector, MapVectorizer, ScanVectorizer

__all__ = [
    "GT_VERSION",
    "GTProvider",
    "MapVector",
    "MapVectorizer",
    "ScanVectorizer",
    "WithGT",
    "camplane_gt",
    "one_hot",
    "rasterise",
    "reference_camplane_gt",
]
