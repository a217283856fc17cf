"""Building the Lightning trainer for a config and running training."""

from __future__ import annotations

import contextlib
import sys
import time
from pathlib import Path

import lightning as L
import torch
from lightning.pytorch.callbacks import LearningRateMonitor, ModelCheckpoint
from lightning.pytorch.loggers import TensorBoardLogger
from lightning.pytorch.strategies import DDPStrategy
from lightning.pytorch.utilities.rank_zero import rank_zero_only

from bimapper.config import Config, save_config, with_absolute_paths
from bimapper.config.io import variant_reference
from bimapper.engine.data import BiMapperData
from bimapper.engine.datasets import check_dataset
from bimapper.engine.module import BiMapperTask
from bimapper.engine.run_folder import AtomicCheckpointIO, RunCSVLogger, check_resume, prepare_run_folder, run_lock
from bimapper.engine.speed import torch_threads
from bimapper.engine.warm_start import load_initial_weights
from bimapper.errors import ConfigError

__all__ = ["EpochLines", "checkpoint_callbacks", "make_trainer", "train"]


def engine_precision(cfg: Config, device_type: str | None = None) -> str:
    """Lightning's precision for ``cfg``: ``train.precision``, or for ``auto`` bf16-mixed on a GPU and
    32-true on the CPU (``device_type``: the device the run uses, default: what ``train.accelerator`` finds)."""
    if cfg.train.precision != "auto":
        return cfg.train.precision
    if device_type is None:
        gpu = torch.cuda.is_available() and cfg.train.accelerator in ("auto", "gpu", "cuda")
    else:
        gpu = device_type == "cuda"
    return "bf16-mixed" if gpu else "32-true"


class EpochLines(L.Callback):
    """One line per epoch (loss, validation mIoU, time) for logs, where a redrawn bar would be hundreds."""

    def on_train_epoch_start(self, trainer: L.Trainer, module: L.LightningModule) -> None:
        self.start = time.perf_counter()

    def on_train_epoch_end(self, trainer: L.Trainer, module: L.LightningModule) -> None:
        if not trainer.is_global_zero:
            return
        m = trainer.callback_metrics
        parts = [f"epoch {trainer.current_epoch + 1}/{trainer.max_epochs}"]
        for key, label in (("train/loss_epoch", "train loss"), ("val/loss", "val loss"), ("val/miou", "val mIoU")):
            if key in m:
                parts.append(f"{label} {float(m[key]):.4f}")
        parts.append(f"{time.perf_counter() - getattr(self, 'start', time.perf_counter()):.0f} s")
        print(", ".join(parts), flush=True)


def checkpoint_callbacks(folder: Path, keep: str) -> list[ModelCheckpoint]:
    """``last.ckpt`` rewritten after every epoch in every mode; ``all`` adds one file per epoch
    (``epochNNN.ckpt``), ``best`` adds ``best.ckpt``, the epoch of the highest validation mIoU."""
    common = dict(dirpath=str(folder), auto_insert_metric_name=False, enable_version_counter=False)
    if keep == "all":  # every epoch is saved, so Lightning's save_last follows every epoch too
        return [ModelCheckpoint(filename="epoch{epoch:03d}", save_top_k=-1, save_last=True, **common)]
    last = ModelCheckpoint(filename="last", save_top_k=1, monitor=None, **common)  # top-1 of no metric: the latest
    if keep == "last":
        return [last]
    return [last, ModelCheckpoint(filename="best", save_top_k=1, monitor="val/miou", mode="max", **common)]


def make_trainer(cfg: Config, run_dir: Path, **overrides) -> L.Trainer:
    """A trainer writing checkpoints, TensorBoard and CSV logs under ``run_dir``; ``overrides`` are
    Trainer arguments (``callbacks`` are added to the checkpoint and LR callbacks)."""
    t = cfg.train
    strategy = "auto"
    if t.devices * t.num_nodes > 1:
        # some parameters get no gradient in some phases (the LV AML head before aml.start_epoch)
        strategy = DDPStrategy(find_unused_parameters=True, process_group_backend=None)
    kwargs = dict(
        max_epochs=t.epochs,
        accelerator=t.accelerator,
        devices=t.devices,
        num_nodes=t.num_nodes,
        strategy=strategy,
        precision=engine_precision(cfg),
        gradient_clip_val=t.grad_clip,
        log_every_n_steps=t.log_every_n_steps,
        default_root_dir=str(run_dir),
        logger=[
            TensorBoardLogger(str(run_dir), name="tensorboard", version=""),
            RunCSVLogger(str(run_dir), name="csv", version=""),  # metrics.csv kept across resumes
        ],
        plugins=[AtomicCheckpointIO()],  # temp file + rename in the checkpoint folder; weights-only loads
        callbacks=[*checkpoint_callbacks(run_dir / "checkpoints", t.keep_checkpoints), LearningRateMonitor("epoch")],
        enable_progress_bar=sys.stderr.isatty(),  # in a log: EpochLines instead of a redrawn bar
        num_sanity_val_steps=0,
        use_distributed_sampler=False,  # BiMapperData shards by itself (engine/sampling.py)
        sync_batchnorm=t.sync_batchnorm,
    )
    if not kwargs["enable_progress_bar"]:
        kwargs["callbacks"].append(EpochLines())
    kwargs["callbacks"] += overrides.pop("callbacks", [])  # added to the run's own, never replacing them
    kwargs.update(overrides)
    return L.Trainer(**kwargs)


def train(
    cfg: Config,
    run_dir: str | Path,
    resume: str | None = None,
    force: bool = False,
    init_from: str | Path | None = None,
    **trainer_overrides,
) -> tuple[L.Trainer, BiMapperTask]:
    """Train ``cfg`` into ``run_dir`` (resolved config, checkpoints/, logs); resume from a checkpoint.

    A ``run_dir`` that already holds a run is refused (:class:`~bimapper.engine.run_folder.RunFolderError`)
    unless ``resume`` is a checkpoint inside it, or ``force`` deletes that run's files first. A resume
    checkpoint is read weights-only and its model and optimiser recipe must equal ``cfg``'s
    (:func:`~bimapper.engine.run_folder.check_resume`); ``train.epochs`` may grow. ``train.threads``
    holds for the training only: the caller's thread count is restored on return. A fresh run starts
    from ``train.init_from``'s model weights (:func:`~bimapper.engine.warm_start.load_initial_weights`),
    or from the checkpoint ``init_from`` where the config names an experiment variant
    (``variant:NAME``, which the experiment runner resolves)."""
    run_dir = Path(run_dir)
    cfg = with_absolute_paths(cfg)  # the stored config (and checkpoints) name the same files from any folder
    if init_from is None and cfg.train.init_from is not None:
        if variant_reference(cfg.train.init_from) is not None:
            raise ConfigError(
                f"train.init_from: {cfg.train.init_from!r} names an experiment variant, which only "
                "`bimapper experiment run` resolves; give a checkpoint file"
            )
        init_from = cfg.train.init_from
    if cfg.train.accelerator in ("gpu", "cuda") and torch.cuda.device_count() < cfg.train.devices:
        raise ConfigError(
            f"train.accelerator: '{cfg.train.accelerator}' with train.devices={cfg.train.devices}, but this machine "
            f"has {torch.cuda.device_count()} CUDA GPU(s); use train.accelerator=cpu (or auto)"
        )
    epoch = None
    if resume is not None:  # before anything is written: readable, weights-only, the same recipe and data
        epoch = check_resume(cfg, resume).get("epoch")
    check_dataset(cfg)
    rank0 = rank_zero_only.rank == 0  # DDP workers re-enter here after rank 0 has set the folder up
    lock = run_lock(run_dir, reentrant=True) if rank0 else contextlib.nullcontext()
    with torch_threads(cfg.train.threads), lock:
        if rank0:
            prepare_run_folder(run_dir, resume, force, epoch)
        run_dir.mkdir(parents=True, exist_ok=True)
        save_config(cfg, run_dir)
        L.seed_everything(cfg.seed, workers=True, verbose=False)
        task = BiMapperTask(cfg)
        if init_from is not None and resume is None:  # a resumed run has its own weights
            fresh = load_initial_weights(task.model, init_from)
            if rank0:
                print(f"initialised from {init_from}; {len(fresh)} weights of this model are new: {_names(fresh)}")
        trainer = make_trainer(cfg, run_dir, **trainer_overrides)
        trainer.fit(task, datamodule=BiMapperData(cfg), ckpt_path=resume)
    return trainer, task


def _names(keys: list[str], most: int = 4) -> str:
    """Weight names grouped by their first two parts (``memory.gates``), the first ``most`` of them."""
    groups = list(dict.fromkeys(".".join(k.split(".")[:2]) for k in keys))
    return ", ".join(groups[:most]) + (f" and {len(groups) - most} more" if len(groups) > most else "") or "none"
