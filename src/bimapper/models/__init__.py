"""Models: the Bi-Mapper network, its streams and variants, chosen by ``model.name`` and composed by
:func:`build_model` from the stream registries."""

from bimapper.models.bimapper import MODELS, BiMapper, ModelSpec, build_model, check_model_config
from bimapper.models.encoder import ImageEncoder, WeightsUnavailableError
from bimapper.models.streams import GV_STREAMS, LV_STREAMS

__all__ = [
    "GV_STREAMS",
    "LV_STREAMS",
    "MODELS",
    "BiMapper",
    "ImageEncoder",
    "ModelSpec",
    "WeightsUnavailableError",
    "build_model",
    "check_model_config",
]
