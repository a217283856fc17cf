"""Cam2BEV 1_FRLR: palette decoding, label geometry and the dataset (docs/cam2bev.md). The synthetic
Cam2BEV export lives in :mod:`bimapper.synthetic.export.cam2bev`."""

from bimapper.cam2bev.labels import LabelGeometry, label_camplane, label_to_grid
from bimapper.cam2bev.palette import OCCLUDED, PALETTE, decode_label

__all__ = ["LabelGeometry", "OCCLUDED", "PALETTE", "decode_label", "label_camplane", "label_to_grid"]
