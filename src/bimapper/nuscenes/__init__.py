"""nuScenes through the official devkit: start-up checks, the map source and the dataset
(docs/nuscenes.md). The nuScenes-format export of the synthetic world lives in
:mod:`bimapper.synthetic.export.nuscenes`."""

from bimapper.nuscenes.checks import MAP_NAMES, check_dataroot, check_map_expansion
from bimapper.nuscenes.maps import NuScenesMapSource, nuscenes_map

__all__ = ["MAP_NAMES", "NuScenesMapSource", "check_dataroot", "check_map_expansion", "nuscenes_map"]
