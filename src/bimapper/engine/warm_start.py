"""Training from a trained checkpoint (``train.init_from``; ``train.freeze``, parts of the model kept
fixed, is :func:`bimapper.engine.module.freeze_modules`): e.g. a memory model started from its
single-frame run, its per-frame path kept (docs/training.md, "Starting from a checkpoint")."""

from __future__ import annotations

from pathlib import Path

import torch

from bimapper.engine.module import read_checkpoint
from bimapper.errors import ConfigError

__all__ = ["load_initial_weights"]


def load_initial_weights(model: torch.nn.Module, path: str | Path) -> list[str]:
    """Copy the model weights of the bimapper checkpoint ``path`` into ``model`` (in place, keeping its
    memory layout). Every weight of the checkpoint must be one of the model's with the same shape (an
    error names the first that is not: another architecture, grid or image size); the model's weights
    the checkpoint lacks (a module it did not have, e.g. a temporal memory) keep their initialisation
    and are returned by name."""
    state = {k[len("model.") :]: v for k, v in read_checkpoint(path)["state_dict"].items() if k.startswith("model.")}
    own = model.state_dict()
    for key, value in state.items():
        if key not in own:
            raise ConfigError(
                f"train.init_from: {path} holds weight '{key}', which the model of this config does not have "
                f"(another model.name or stream kind?)"
            )
        if own[key].shape != value.shape:
            raise ConfigError(
                f"train.init_from: {path} holds '{key}' of shape {tuple(value.shape)}, the model of this config "
                f"{tuple(own[key].shape)} (another grid, image size or width?)"
            )
    if not state:
        raise ConfigError(f"train.init_from: {path} holds no model weights")
    return sorted(model.load_state_dict(state, strict=False).missing_keys)
