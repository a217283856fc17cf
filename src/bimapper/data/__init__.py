"""Data: the batch schema, the class registry and the dataset protocol (the adapters live in their own
packages; the registry of them is :mod:`bimapper.engine.datasets`)."""

from bimapper.data import batch
from bimapper.data.batch import SCHEMA, collate, to_device, validate
from bimapper.data.classes import CLASS_SETS, ClassSet, get_class_set

__all__ = ["CLASS_SETS", "SCHEMA", "ClassSet", "batch", "collate", "get_class_set", "to_device", "validate"]
