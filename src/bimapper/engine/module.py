"""The Lightning module: model, losses, optimiser and schedule, validation metrics, checkpoint payload."""

from __future__ import annotations

import random
from typing import Any

import lightning as L
import numpy as np
import torch

from bimapper import __version__
from bimapper.config import Config, config_from_dict, to_data
from bimapper.data.classes import get_class_set
from bimapper.losses import compute_losses
from bimapper.metrics import BEVMetrics, IoUAccumulator
from bimapper.models import build_model
from bimapper.rigs import load_rig

__all__ = ["BiMapperTask", "CHECKPOINT_KEY", "build_train_model", "make_optimizer"]

CHECKPOINT_KEY = "bimapper"


def build_train_model(cfg: Config) -> torch.nn.Module:
    """The model of ``cfg`` in the engine's memory layout (``train.channels_last``), on the CPU."""
    model = build_model(cfg)
    if cfg.train.channels_last:
        model.to(memory_format=torch.channels_last)
    return model


def make_optimizer(model: torch.nn.Module, cfg: Config) -> torch.optim.Adam:
    """Adam with ``train.lr`` / ``train.weight_decay``.

    Fused (one kernel over all parameters: 32 ms vs 77-98 ms per tiny-preset step on this CPU) except under fp16 loss
    scaling, where Lightning cannot clip a fused optimiser's gradients.
    """
    t = cfg.train
    fused = t.precision not in ("16-mixed", "16")
    return torch.optim.Adam(model.parameters(), lr=t.lr, weight_decay=t.weight_decay, fused=fused)


def _rng_state() -> dict[str, Any]:
    """RNG states as plain types and tensors (what ``torch.load(weights_only=True)`` accepts)."""
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    version, internal, gauss = random.getstate()
    return {
        "torch": torch.get_rng_state(),
        "numpy": [kind, torch.from_numpy(keys.astype(np.int64)), int(pos), int(has_gauss), float(cached)],
        "python": [version, list(internal), gauss],
    }


def _set_rng_state(rng: dict[str, Any]) -> None:
    torch.set_rng_state(rng["torch"])
    kind, keys, pos, has_gauss, cached = rng["numpy"]
    np.random.set_state((kind, keys.numpy().astype(np.uint32), pos, has_gauss, cached))
    version, internal, gauss = rng["python"]
    random.setstate((version, tuple(internal), gauss))


class BiMapperTask(L.LightningModule):
    """Trains and validates a model built from ``cfg``; the AML schedule follows ``current_epoch``."""

    def __init__(self, cfg: Config) -> None:
        super().__init__()
        self.cfg = cfg
        self.model = build_train_model(cfg)
        self.classes = get_class_set(cfg.data.classes)
        self.grid = cfg.grid.build()
        self._val: BEVMetrics | None = None
        self._val_plane: IoUAccumulator | None = None

    def forward(self, batch: dict) -> dict[str, torch.Tensor]:
        return self.model(batch)

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        losses = compute_losses(self.model(batch), batch, self.current_epoch, self.cfg)
        bs = batch["images"].shape[0]
        for name, value in losses.items():
            self.log(
                f"train/{name}",
                value,
                on_step=True,
                on_epoch=True,
                prog_bar=name == "loss",
                batch_size=bs,
                sync_dist=True,
            )
        return losses["loss"]

    def on_validation_epoch_start(self) -> None:
        self._val = BEVMetrics(self.classes, self.grid, chamfer=False)
        fg = [i for i in range(self.classes.num_classes) if i != self.classes.background]
        self._val_plane = IoUAccumulator(self.classes.num_classes, fg)

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        out = self.model(batch)
        losses = compute_losses(out, batch, self.current_epoch, self.cfg)
        self.log("val/loss", losses["loss"], batch_size=batch["images"].shape[0], sync_dist=True)
        self._val.update(out["bev_logits"].float(), batch["bev_gt"], batch.get("bev_valid"))
        if "camplane_logits" in out and "camplane_gt" in batch:
            logits = out["camplane_logits"].float().flatten(0, 1)
            gt = torch.nn.functional.one_hot(batch["camplane_gt"].flatten(0, 1).argmax(1), self.classes.num_classes)
            self._val_plane.update(logits, gt.permute(0, 3, 1, 2), batch["camplane_valid"].flatten(0, 1))

    def on_validation_epoch_end(self) -> None:
        metrics = self._val.compute()
        self.log("val/miou", metrics.get("miou", 0.0), sync_dist=True)
        for i, name in enumerate(self.classes.names):
            if i != self.classes.background:
                self.log(f"val/iou_{name}", metrics["iou"][i], sync_dist=True)
        if self._val_plane.union.sum() > 0:
            self.log("val/asl_miou", self._val_plane.compute()["miou"], sync_dist=True)

    def configure_optimizers(self):
        t = self.cfg.train
        opt = make_optimizer(self.model, self.cfg)
        sched = torch.optim.lr_scheduler.MultiStepLR(opt, milestones=list(t.milestones), gamma=t.gamma)
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "epoch"}}

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint[CHECKPOINT_KEY] = {
            "config": to_data(self.cfg),
            "classes": list(self.classes.names),
            "grid": self.grid.to_dict(),
            "rig": load_rig(self.cfg.data.rig).to_dict(),
            "version": __version__,
            "rng": _rng_state(),
        }

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        rng = checkpoint.get(CHECKPOINT_KEY, {}).get("rng")
        if rng is not None:
            _set_rng_state(rng)

    @classmethod
    def from_checkpoint(cls, path: str, map_location: str = "cpu") -> BiMapperTask:
        """Rebuild the task (config, model weights) from a checkpoint file."""
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
        task = cls(config_from_dict(ckpt[CHECKPOINT_KEY]["config"]))
        task.load_state_dict(ckpt["state_dict"])
        return task
