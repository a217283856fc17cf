"""The training-budget factor (docs/training.md, "The training budget"): one number that scales how
much a recipe trains on.

``with_budget(cfg, k)`` multiplies the *training samples seen* by ``k``:

* synthetic world: ``k`` times the training scenes (distinct drives, in the same training towns)
  and ``k`` times ``train.samples_per_epoch``; the epochs, and so the learning-rate milestones and
  the AML start (in epochs), stay, so every schedule point keeps its place in the run;
* a fixed dataset (nuScenes, Cam2BEV): there is no more data to draw, so ``k`` times the steps:
  ``samples_per_epoch`` times ``k`` where one is set, else ``k`` times the epochs with the
  milestones and the AML start scaled alike.

``k = 1`` returns ``cfg`` unchanged (so a 1x row shares its records with the recipe's own).
"""

from __future__ import annotations

import math

from bimapper.config.io import with_overrides
from bimapper.config.schema import Config
from bimapper.errors import ConfigError

__all__ = ["with_budget"]


def with_budget(cfg: Config, factor: float) -> Config:
    """``cfg`` training on ``factor`` times the samples (see the module docstring)."""
    if not (isinstance(factor, (int, float)) and math.isfinite(factor) and 0 < factor <= 100):
        raise ConfigError(f"training budget: expected a factor in (0, 100], got {factor!r}")
    if factor == 1:
        return cfg
    t = cfg.train
    sets = []
    if cfg.data.dataset == "synthetic":
        scenes = dict(cfg.data.synthetic.scenes)
        scenes["train"] = max(1, round(scenes["train"] * factor))
        sets.append("data.synthetic.scenes={" + ", ".join(f"{k}: {v}" for k, v in scenes.items()) + "}")
        if t.samples_per_epoch is not None:
            sets.append(f"train.samples_per_epoch={max(1, round(t.samples_per_epoch * factor))}")
    elif t.samples_per_epoch is not None:
        sets.append(f"train.samples_per_epoch={max(1, round(t.samples_per_epoch * factor))}")
    else:
        sets.append(f"train.epochs={max(1, round(t.epochs * factor))}")
        sets.append("train.milestones=[" + ", ".join(str(round(m * factor)) for m in t.milestones) + "]")
        sets.append(f"model.aml.start_epoch={round(cfg.model.aml.start_epoch * factor)}")
    return with_overrides(cfg, sets)
