"""The Lightning module: model, losses, optimiser and schedule, validation metrics, checkpoint payload."""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch

from bimapper import __version__
from bimapper.config import Config, config_from_dict, to_data, with_overrides
from bimapper.data.classes import get_class_set
from bimapper.engine.speed import compiled_step
from bimapper.errors import BimapperError, ConfigError
from bimapper.losses import BiMapperLoss
from bimapper.metrics import IoUAccumulator
from bimapper.models import build_model
from bimapper.rigs import Rig, load_rig, rig_from_dict

__all__ = [
    "BiMapperTask",
    "CHECKPOINT_KEY",
    "build_train_model",
    "clip_forward",
    "split_frames",
    "export_weights",
    "freeze_modules",
    "make_optimizer",
    "read_checkpoint",
]

CHECKPOINT_KEY = "bimapper"


def build_train_model(cfg: Config, rig: Rig | None = None) -> torch.nn.Module:
    """The model of ``cfg`` (for ``rig``'s cameras; default ``data.rig``) in the engine's memory layout
    (``train.channels_last``), on the CPU."""
    model = build_model(cfg, rig)
    if cfg.train.channels_last:
        model.to(memory_format=torch.channels_last)
    return model


def make_optimizer(model: torch.nn.Module, cfg: Config) -> torch.optim.Adam:
    """Adam with ``train.lr`` / ``train.weight_decay``.

    Fused (one kernel over all parameters; measured in docs/PERFORMANCE.md) except under fp16 loss
    scaling, where Lightning cannot clip a fused optimiser's gradients.
    """
    t = cfg.train
    fused = t.precision not in ("16-mixed", "16")
    return torch.optim.Adam(model.parameters(), lr=t.lr, weight_decay=t.weight_decay, fused=fused)


def split_frames(batch: dict, clip: int) -> list[dict]:
    """A frame-major batch of ``clip`` x B samples -> ``clip`` batches of B (tensors along the batch axis,
    ``meta`` lists alike): frame t of every slot in batch t."""
    n = batch["images"].shape[0]
    assert n % clip == 0, f"a clip batch of {n} samples is not {clip} frames of equal slots"
    b = n // clip
    return [
        {k: (v[t * b : (t + 1) * b] if isinstance(v, (torch.Tensor, list)) else v) for k, v in batch.items()}
        for t in range(clip)
    ]


def clip_forward(forward, loss_fn, batch: dict, memory: dict | None, clip: int, epoch: int):
    """The loss terms of a temporal model over a training clip, and the memory after it. ``batch`` holds
    ``clip`` consecutive frames of every slot, frame-major (:class:`bimapper.engine.sampling.StreamSampler`
    with ``clip``); the state is carried from frame to frame *with* its graph, so one backward of the
    mean loss reaches back through the whole clip (truncated back-propagation through time; the
    caller detaches the state between clips). ``clip`` 1 is the one-frame streaming step."""
    frames = split_frames(batch, clip)
    total: dict[str, torch.Tensor] = {}
    for frame in frames:
        out = forward(frame, memory)
        memory = out.pop("memory")
        for name, value in loss_fn(out, frame, epoch).items():
            total[name] = total[name] + value if name in total else value
    return {name: value / clip for name, value in total.items()}, memory


def _rng_state() -> dict[str, Any]:
    """RNG states as plain types and tensors (what ``torch.load(weights_only=True)`` accepts)."""
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    version, internal, gauss = random.getstate()
    state = {
        "torch": torch.get_rng_state(),
        "numpy": [kind, torch.from_numpy(keys.astype(np.int64)), int(pos), int(has_gauss), float(cached)],
        "python": [version, list(internal), gauss],
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state()  # this process's device (dropout on the GPU draws from it)
    return state


def _set_rng_state(rng: dict[str, Any]) -> None:
    torch.set_rng_state(rng["torch"])
    if "cuda" in rng and torch.cuda.is_available():
        torch.cuda.set_rng_state(rng["cuda"])
    kind, keys, pos, has_gauss, cached = rng["numpy"]
    np.random.set_state((kind, keys.numpy().astype(np.uint32), pos, has_gauss, cached))
    version, internal, gauss = rng["python"]
    random.setstate((version, tuple(internal), gauss))


def freeze_modules(model: torch.nn.Module, names: tuple[str, ...] | list[str]) -> list[torch.nn.Module]:
    """Turn off the gradients of the submodules ``names`` of ``model`` (dotted, as in
    ``model.named_modules()``) and return them: the caller keeps them in eval mode, so that their
    BatchNorm statistics stay as trained. An unknown name is an error listing the top-level ones."""
    modules = dict(model.named_modules())
    frozen = []
    for name in names:
        if not name or name not in modules:
            top = [n for n, _ in model.named_children()]
            raise ConfigError(f"train.freeze: the model has no submodule {name!r}; its top-level ones: {top}")
        for p in modules[name].parameters():
            p.requires_grad_(False)
        frozen.append(modules[name])
    return frozen


class BiMapperTask(L.LightningModule):
    """Trains and validates a model built from ``cfg`` for ``rig`` (default: ``data.rig`` read from disk;
    a checkpoint's own rig on load); the AML schedule follows ``current_epoch``."""

    def __init__(self, cfg: Config, rig: Rig | None = None) -> None:
        super().__init__()
        self.cfg = cfg
        self.rig = rig if rig is not None else load_rig(cfg.data.rig)
        self.model = build_train_model(cfg, self.rig)
        self.loss = BiMapperLoss(cfg)
        self.classes = get_class_set(cfg.data.classes)
        self.grid = cfg.grid.build()
        self._val: IoUAccumulator | None = None
        self._val_plane: IoUAccumulator | None = None
        self._val_loss = torch.zeros(2, dtype=torch.float64)
        self._resume_rng: dict[str, Any] | None = None  # a resumed checkpoint's RNG, until its epoch starts
        self._memory: dict | None = None  # model.temporal: the training state carried between steps
        self._val_memory: dict | None = None
        self._train_forward = compiled_step(cfg, self.model.forward)  # train.compile; a function, not a module
        self._frozen = freeze_modules(self.model, cfg.train.freeze)
        self.train()  # Lightning keeps each submodule's mode as it finds it: the frozen ones start in eval

    def train(self, mode: bool = True) -> BiMapperTask:
        """Lightning's mode switch, the ``train.freeze`` submodules kept in eval mode (their BatchNorm
        statistics fixed)."""
        super().train(mode)
        for module in self._frozen:
            module.eval()
        return self

    def forward(self, batch: dict) -> dict[str, torch.Tensor]:
        return self.model(batch)

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        if self.model.temporal:  # streaming: the state of the same slots one clip earlier, detached
            losses, mem = clip_forward(
                self._train_forward, self.loss, batch, self._memory, self.cfg.model.temporal.clip, self.current_epoch
            )
            self._memory = {**mem, "state": mem["state"].detach()}
            bs = batch["images"].shape[0] // self.cfg.model.temporal.clip
        else:
            losses = self.loss(self._train_forward(batch), batch, self.current_epoch)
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
        self._val_memory = None
        self._val = IoUAccumulator(self.classes.num_classes, list(self.classes.scored))
        self._val_plane = IoUAccumulator(self.classes.num_classes, list(self.classes.scored))
        self._val_loss = torch.zeros(2, dtype=torch.float64)  # sum of per-sample losses, samples

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        if self.model.temporal:  # one slot in split order (engine/data.py): the state carried through
            out = self.model(batch, self._val_memory)
            self._val_memory = out.pop("memory")
        else:
            out = self.model(batch)
        losses = self.loss(out, batch, self.current_epoch)
        bs = batch["images"].shape[0]
        self._val_loss += torch.tensor([float(losses["loss"]) * bs, bs], dtype=torch.float64)
        self._val.update(out["bev_logits"].float(), batch["bev_gt"], batch.get("bev_valid"))
        if "camplane_logits" in out and "camplane_gt" in batch:
            logits = out["camplane_logits"].float().flatten(0, 1)
            gt = torch.nn.functional.one_hot(batch["camplane_gt"].flatten(0, 1).argmax(1), self.classes.num_classes)
            self._val_plane.update(logits, gt.permute(0, 3, 1, 2), batch["camplane_valid"].flatten(0, 1))

    def on_validation_epoch_end(self) -> None:
        # intersections, unions and loss sums pooled over the ranks (each sample is on exactly one rank:
        # engine/sampling.ShardSampler), so the logged IoU is the split's, as `bimapper eval` computes it;
        # one collective on every rank, never a conditional one
        parts = [self._val.inter, self._val.union, self._val_plane.inter, self._val_plane.union, self._val_loss]
        flat = torch.cat([p.flatten() for p in parts]).to(self.device)
        pooled = self.trainer.strategy.reduce(flat, reduce_op="sum").cpu().double()
        for p in parts:
            p.copy_(pooled[: p.numel()].view_as(p))
            pooled = pooled[p.numel() :]
        metrics = self._val.compute()
        log = {"val/loss": float(self._val_loss[0] / self._val_loss[1].clamp_min(1)), "val/miou": metrics["miou"]}
        log.update({f"val/iou_{self.classes.names[i]}": metrics["iou"][i] for i in self.classes.scored})
        if self._val_plane.union.sum() > 0:  # the same on every rank after pooling
            log["val/asl_miou"] = self._val_plane.compute()["miou"]
        self.log_dict(log, sync_dist=False)  # already global: identical on every rank

    def configure_gradient_clipping(
        self, optimizer: torch.optim.Optimizer, gradient_clip_val: float | None = None, gradient_clip_algorithm=None
    ) -> None:
        """Lightning's clipping, except under bf16 autocast (``bf16-mixed``, the GPU default): there its
        mixed-precision plugin refuses to clip a fused optimiser's gradients although bf16 needs no loss
        scaling, so the norm is clipped here directly (what the plugin would compute)."""
        if gradient_clip_val and self.trainer.precision == "bf16-mixed":
            torch.nn.utils.clip_grad_norm_(self.parameters(), gradient_clip_val)
            return
        super().configure_gradient_clipping(optimizer, gradient_clip_val, gradient_clip_algorithm)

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
            "rig": self.rig.to_dict(),
            "version": __version__,
            "rng": _rng_state(),
        }

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        # applied when the resumed epoch starts: Lightning draws from the global RNG while it sets up the
        # data after restoring, which an uninterrupted run did before the checkpoint was taken
        self._resume_rng = checkpoint.get(CHECKPOINT_KEY, {}).get("rng")

    def on_train_epoch_start(self) -> None:
        self._memory = None  # every epoch starts its walks afresh (so a resumed epoch is the same)
        if self._resume_rng is not None:
            _set_rng_state(self._resume_rng)
            self._resume_rng = None

    @classmethod
    def from_checkpoint(cls, path: str | Path, map_location: str = "cpu") -> BiMapperTask:
        """Rebuild the task (config, the checkpoint's own rig, model weights) from a checkpoint file;
        nothing but the file is read (no rig file, no ImageNet weights)."""
        ckpt = read_checkpoint(path, map_location)
        payload = ckpt[CHECKPOINT_KEY]
        cfg = config_from_dict(payload["config"])
        rig = rig_from_dict(payload["rig"], source=f"{path}: rig", default_name="checkpoint-rig")
        if cfg.model.encoder.pretrained:  # the weights come from the checkpoint, not from ImageNet
            cfg = with_overrides(cfg, ["model.encoder.pretrained=false"])
        task = cls(cfg, rig)
        try:
            task.load_state_dict(ckpt["state_dict"])
        except RuntimeError as exc:  # missing / unexpected keys, other shapes
            lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
            raise BimapperError(
                f"checkpoint {path}: its weights do not fit the model its config builds "
                f"(model.name '{cfg.model.name}'): {' '.join(lines[1:3])[:400]}"
            ) from None
        return task


def read_checkpoint(path: str | Path, map_location: str = "cpu") -> dict[str, Any]:
    """A bimapper checkpoint's content, loaded with ``weights_only=True`` (no code runs from the file)."""
    path = Path(path)
    if not path.is_file():
        raise BimapperError(f"checkpoint {path} does not exist")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # zero bytes, truncated, not a torch file, or a pickle that asks to run code
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise BimapperError(
            f"checkpoint {path} cannot be read ({path.stat().st_size} bytes) as a weights-only torch checkpoint: "
            f"{type(exc).__name__}: {first[:300]}"
        ) from None
    if not isinstance(ckpt, dict) or CHECKPOINT_KEY not in ckpt or "state_dict" not in ckpt:
        raise BimapperError(f"{path} is not a bimapper checkpoint (no '{CHECKPOINT_KEY}' payload or state_dict)")
    return ckpt


def export_weights(checkpoint: str | Path, out: str | Path) -> Path:
    """Write a weights-only copy of a training checkpoint to ``out`` for sharing: the model weights and
    the bimapper payload (config, classes, grid, rig, version), without the optimiser state, the loops'
    progress and the RNG state. :meth:`BiMapperTask.from_checkpoint` (``eval``, ``predict``) loads it
    like the original; it cannot resume training. Written atomically (temp file + rename)."""
    ckpt = read_checkpoint(checkpoint)
    payload = {k: v for k, v in ckpt[CHECKPOINT_KEY].items() if k != "rng"}
    payload["exported_from"] = {"epoch": int(ckpt.get("epoch", -1)), "global_step": int(ckpt.get("global_step", -1))}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    torch.save({"state_dict": ckpt["state_dict"], CHECKPOINT_KEY: payload}, tmp)
    tmp.replace(out)
    return out
