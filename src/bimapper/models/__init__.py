"""Models: the Bi-Mapper network, its streams and variants, chosen by ``model.name``."""

from bimapper.models.bimapper import MODELS, BiMapper, build_model, check_model_config
from bimapper.models.encoder import ImageEncoder, WeightsUnavailableError

__all__ = ["MODELS", "BiMapper", "ImageEncoder", "WeightsUnavailableError", "build_model", "check_model_config"]
