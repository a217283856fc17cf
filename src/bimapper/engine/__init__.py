"""The library API under the CLI: training (Lightning task, data module, trainer), evaluation,
inference, ground-truth preparation, the demo, the fusion-balance diagnostic, and the dataset registry.

    from bimapper.engine import Predictor, evaluate, fusion_balance, prepare_ground_truth, render_split, run_demo, train
"""

from bimapper.engine.balance import fusion_balance
from bimapper.engine.data import BiMapperData, make_dataset
from bimapper.engine.datasets import DATASETS, DatasetSpec, open_dataset
from bimapper.engine.demo import run_demo
from bimapper.engine.evaluate import evaluate, evaluate_checkpoint
from bimapper.engine.module import BiMapperTask
from bimapper.engine.predict import Prediction, Predictor
from bimapper.engine.prepare import prepare_ground_truth
from bimapper.engine.train import make_trainer, train
from bimapper.synthetic.cache import render_split

__all__ = [
    "DATASETS",
    "BiMapperData",
    "BiMapperTask",
    "DatasetSpec",
    "Prediction",
    "Predictor",
    "evaluate",
    "evaluate_checkpoint",
    "fusion_balance",
    "make_dataset",
    "make_trainer",
    "open_dataset",
    "prepare_ground_truth",
    "render_split",
    "run_demo",
    "train",
]
