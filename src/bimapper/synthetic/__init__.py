"""The synthetic driving world: procedural towns (a map source), scenes, a multi-camera renderer and
the dataset that serves them in the batch schema (docs/synthetic.md)."""

from bimapper.synthetic.dataset import SyntheticDataset, read_sample, render_sample, synthetic_map, write_sample
from bimapper.synthetic.lighting import Lighting
from bimapper.synthetic.render import RenderConfig, Renderer
from bimapper.synthetic.scene import SceneConfig, make_scene
from bimapper.synthetic.town import TownConfig, generate_town

__all__ = [
    "Lighting",
    "RenderConfig",
    "Renderer",
    "SceneConfig",
    "SyntheticDataset",
    "TownConfig",
    "generate_town",
    "make_scene",
    "read_sample",
    "render_sample",
    "synthetic_map",
    "write_sample",
]
