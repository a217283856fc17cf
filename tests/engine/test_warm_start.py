"""Training from a trained checkpoint (``train.init_from``) with parts of the model fixed
(``train.freeze``): a memory model started from its single-frame run."""

import pytest
import torch

from bimapper.config import load_config
from bimapper.engine.module import build_train_model, freeze_modules, read_checkpoint
from bimapper.engine.warm_start import load_initial_weights
from bimapper.errors import ConfigError


def test_a_memory_model_starts_from_a_single_frame_run_with_its_streams_fixed(trained_run, tiny_overrides, tmp_path):
    from bimapper.engine import train

    start = trained_run / "checkpoints" / "last.ckpt"
    sets = [*tiny_overrides, "model.temporal.enabled=true", f"train.init_from={start}", "train.freeze=[gv, lv]"]
    train(load_config("tiny-cpu", sets), tmp_path / "run", enable_progress_bar=False)
    before = read_checkpoint(start)["state_dict"]
    after = read_checkpoint(tmp_path / "run" / "checkpoints" / "last.ckpt")["state_dict"]
    streams = [k for k in before if k.startswith(("model.gv.", "model.lv."))]
    assert any("running_mean" in k for k in streams)  # BatchNorm statistics are among them
    assert all(torch.equal(before[k], after[k]) for k in streams)  # started from the run, kept fixed
    decoder = [k for k in before if k.startswith("model.decoder.") and before[k].is_floating_point()]
    assert any(not torch.equal(before[k], after[k]) for k in decoder)  # trained on
    memory = [k for k in after if k.startswith("model.memory.")]
    assert memory and not any(k in before for k in memory)  # the new module, initialised fresh
    # the stored config names the start checkpoint by its absolute path
    assert str(start.resolve()) in (tmp_path / "run" / "config.yaml").read_text()


def test_a_start_checkpoint_of_another_model_and_an_unknown_frozen_module_are_errors(trained_run, tiny_overrides):
    start = trained_run / "checkpoints" / "last.ckpt"
    other = build_train_model(load_config(["tiny-cpu", "models/ipm_cb"], tiny_overrides))
    with pytest.raises(ConfigError, match=r"train.init_from: .*holds weight '.*', which the model of this config"):
        load_initial_weights(other, start)
    wider = build_train_model(load_config("tiny-cpu", [*tiny_overrides, "grid.xbound=[-20,20,0.5]"]))
    with pytest.raises(ConfigError, match=r"of shape .* \(another grid"):
        load_initial_weights(wider, start)
    same = build_train_model(load_config("tiny-cpu", tiny_overrides))
    assert load_initial_weights(same, start) == []  # every weight taken, none new
    with pytest.raises(ConfigError, match=r"train.freeze: the model has no submodule 'encoder'; its top-level"):
        freeze_modules(same, ["encoder"])


def test_a_variant_reference_outside_an_experiment_is_an_error(tiny_overrides, tmp_path):
    from bimapper.engine import train

    cfg = load_config("tiny-cpu", [*tiny_overrides, "train.init_from=variant:single"])
    with pytest.raises(ConfigError, match="names an experiment variant, which only `bimapper experiment run`"):
        train(cfg, tmp_path / "run")
