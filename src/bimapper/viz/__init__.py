"""Pictures: matplotlib figures a person would rather look at than read (Agg backend, PNG files)."""

from bimapper.viz.footprints import plot_camplane_footprints

__all__ = ["plot_camplane_footprints"]
