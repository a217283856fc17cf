"""The training engine on Lightning: task module, data module, trainer, evaluation."""

from bimapper.engine.data import BiMapperData, make_dataset
from bimapper.engine.module import BiMapperTask
from bimapper.engine.train import make_trainer, train

__all__ = ["BiMapperData", "BiMapperTask", "make_dataset", "make_trainer", "train"]
