"""The training-budget factor: more training scenes and steps, schedule points kept in place."""

import pytest

from bimapper.config import load_config
from bimapper.config.budget import with_budget
from bimapper.errors import ConfigError
from bimapper.experiments import load_experiment
from bimapper.experiments.spec import config_hash


def test_synthetic_budget_scales_training_scenes_and_samples_not_the_schedule():
    cfg = load_config("synthetic-demo")
    four = with_budget(cfg, 4)
    assert four.data.synthetic.scenes == {"train": 96, "val": 4, "test": 4}  # held-out splits unchanged
    assert four.data.synthetic.towns == cfg.data.synthetic.towns  # the same training towns, more drives
    assert four.train.samples_per_epoch == 960 and four.train.epochs == 10 and four.train.milestones == (9,)
    assert four.model.aml.start_epoch == cfg.model.aml.start_epoch
    assert with_budget(cfg, 1) is cfg


def test_a_fixed_dataset_budget_scales_the_epochs_with_milestones_and_aml_start():
    cfg = load_config("nuscenes-paper")
    assert cfg.train.samples_per_epoch is None
    two = with_budget(cfg, 2)
    assert two.train.epochs == 2 * cfg.train.epochs
    assert two.train.milestones == tuple(2 * m for m in cfg.train.milestones)
    assert two.model.aml.start_epoch == 2 * cfg.model.aml.start_epoch
    with pytest.raises(ConfigError, match=r"training budget: expected a factor in \(0, 100\], got 0"):
        with_budget(cfg, 0)


def test_an_experiment_variants_budget_changes_its_hash_and_1x_shares_the_recipes(tmp_path):
    (tmp_path / "b.yaml").write_text(
        "base: synthetic-demo\nvariants:\n  - {name: one}\n  - {name: one-1x, budget: 1}\n  - {name: four, budget: 4}\n"
    )
    exp = load_experiment(tmp_path / "b.yaml")
    hashes = [config_hash(exp.config(v, 0)) for v in exp.variants]
    assert hashes[0] == hashes[1] != hashes[2]
    assert exp.config(exp.variant("four"), 0).data.synthetic.scenes["train"] == 96
    (tmp_path / "bad.yaml").write_text("base: synthetic-demo\nvariants:\n  - {name: x, budget: -2}\n")
    with pytest.raises(ConfigError, match=r"variants\[0\]\.budget: expected a training-budget factor"):
        load_experiment(tmp_path / "bad.yaml")
