"""``bimapper gpu-check`` (``make gpu-check``): the GPU path in one short run that fits a borrowed slot.

Everything the GPU part needs is made first on the CPU (a small synthetic world at the paper's
128 x 352 input and its ground truth, a nuScenes-format export of it read back through the devkit);
then five stages run, each under its own time limit, and one table is printed:

1. ``train``: training steps of the paper-size Bi-Mapper and two baselines (LSS, HDMapNet) on the
   synthetic world under the engine's precision (bf16 autocast on a GPU): samples/s, peak memory.
2. ``nuscenes``: the same for Bi-Mapper on the nuScenes-format export through the devkit.
3. ``eval``: a short Lightning training on the device writes a checkpoint; it is evaluated on the
   device and on the CPU (fp32), and the mIoU and the logits must agree.
4. ``latency``: batch-1 inference of that checkpoint, eager / ``torch.compile`` / onnxruntime
   (its CUDA provider when installed).
5. ``ddp``: a single-process DDP training (NCCL on a GPU, gloo on the CPU) for a few steps.

``--dry-run`` runs every stage on the CPU with the tiny preset and a handful of steps (what CI
runs); the exit status is non-zero when any stage fails or overruns its limit.
"""

from __future__ import annotations

import signal
import statistics
import time
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from bimapper.config import Config, load_config, with_overrides
from bimapper.errors import BimapperError

__all__ = ["GpuCheck", "STAGES", "run_gpu_check"]

STAGES = ("train", "nuscenes", "eval", "latency", "ddp")
_WORLD = [
    "data.synthetic.towns={train: 1, val: 1, test: 1}",
    "data.synthetic.scenes={train: 2, val: 1, test: 1}",
    "data.synthetic.frames=4",
    "train.num_workers=2",
    "model.encoder.pretrained=false",
]


_GRACE_S = 30.0  # beyond a stage's own limit (its step loops stop at the limit; building and tearing down take time)


class StageTimeoutError(BimapperError):
    """A stage ran past its time limit."""


@contextmanager
def _limit(seconds: float) -> Iterator[None]:
    """Raise :class:`StageTimeoutError` in the main thread after ``seconds`` (SIGALRM)."""

    def expire(signum, frame):
        raise StageTimeoutError(f"ran past its limit of {seconds:.0f} s")

    old = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@dataclass
class GpuCheck:
    """The plan: where to work, on which device, how many steps, each stage's limit in seconds."""

    work: Path
    dry_run: bool = False
    steps: int = 200
    stage_limit_s: float = 60.0
    rows: list[dict[str, Any]] = field(default_factory=list)

    @property
    def device(self) -> str:
        return "cpu" if self.dry_run else "cuda"

    @property
    def preset(self) -> str:
        """The paper-size model at 128 x 352 on the synthetic world; the tiny preset for a dry run."""
        return "tiny-cpu" if self.dry_run else "synthetic"

    def overrides(self) -> list[str]:
        """The small world, its caches and (dry run) a batch of 2, over :attr:`preset` and a model row."""
        caches = [f"data.synthetic.cache={self.work / 'data'}", f"gt.cache={self.work / 'gt'}"]
        return [*_WORLD, *caches, *(["train.batch_size=2"] if self.dry_run else [])]

    def base(self) -> Config:
        return load_config(self.preset, self.overrides())

    # ---- preparation on the CPU ---------------------------------------------------------------------

    def prepare(self) -> dict[str, Config]:
        """Render, rasterise and export everything the stages read; returns the stage configs."""
        from bimapper.engine.prepare import prepare_ground_truth
        from bimapper.synthetic.cache import render_split
        from bimapper.synthetic.export.nuscenes import export_config, export_nuscenes

        base = self.base()
        for split in ("train", "val"):
            render_split(base, split, self.work / "data", workers=2)
            prepare_ground_truth(base, split)
        nusc_root = self.work / "nuscenes"
        if not (nusc_root / "bimapper_export.json").is_file():
            export_nuscenes(export_config(base), nusc_root)
        nusc = with_overrides(
            base,
            [
                "data.dataset=nuscenes",
                f"data.root={nusc_root}",
                "data.nuscenes.version=v1.0-mini",
                "data.nuscenes.splits={train: mini_train, val: mini_val, test: mini_val}",
                f"gt.cache={self.work / 'gt-nuscenes'}",
            ],
        )
        prepare_ground_truth(nusc, "train")
        return {"synthetic": base, "nuscenes": nusc}

    # ---- stages -------------------------------------------------------------------------------------

    def _steps(self, cfg: Config, label: str, budget_s: float) -> dict[str, Any]:
        from bimapper.bench.train import TrainSetup

        dev = torch.device(self.device)
        if dev.type == "cuda":
            torch.cuda.reset_peak_memory_stats(dev)
        setup = TrainSetup(cfg, dev)
        setup.step()  # warm-up: kernels, allocator, workers
        times, start = [], time.perf_counter()
        while len(times) < self.steps and time.perf_counter() - start < budget_s:
            times.append(setup.step()["total"])
        peak = torch.cuda.max_memory_allocated(dev) / 2**30 if dev.type == "cuda" else float("nan")
        median = statistics.median(times)
        return {
            "what": label,
            "result": f"{len(times)} steps, {cfg.train.batch_size / median:.2f} samples/s, "
            + (f"peak {peak:.1f} GiB" if peak == peak else "peak memory n/a on the CPU"),
            "samples_per_s": cfg.train.batch_size / median,
            "steps": len(times),
            "peak_gib": peak,
        }

    def stage_train(self, cfgs: dict[str, Config]) -> list[dict[str, Any]]:
        rows = []
        for model in ("bimapper", "lss", "hdmapnet"):
            cfg = load_config([self.preset, f"models/{model}"], self.overrides())
            rows.append(self._steps(cfg, f"{model}, synthetic world", self.stage_limit_s / 4))
        return rows

    def stage_nuscenes(self, cfgs: dict[str, Config]) -> list[dict[str, Any]]:
        return [
            self._steps(cfgs["nuscenes"], "bimapper, nuScenes-format export via the devkit", self.stage_limit_s / 2)
        ]

    def _gpu_precision(self) -> list[str]:
        """The Lightning runs of a dry run use the GPU's default precision (bf16 autocast) on the CPU, so the
        GPU's precision plugin, clipping and fused optimiser run here too."""
        return ["train.precision=bf16-mixed"] if self.dry_run else []

    def _checkpoint(self, cfgs: dict[str, Config]) -> Path:
        from bimapper.engine import train

        run = self.work / "eval-run"
        cfg = with_overrides(
            cfgs["synthetic"],
            ["train.epochs=1", "train.samples_per_epoch=4", "train.val_samples=2", "train.keep_checkpoints=last"]
            + self._gpu_precision(),
        )
        train(cfg, run, force=True, enable_progress_bar=False, accelerator="gpu" if not self.dry_run else "cpu")
        return run / "checkpoints" / "last.ckpt"

    def stage_eval(self, cfgs: dict[str, Config]) -> list[dict[str, Any]]:
        from bimapper.data.batch import collate
        from bimapper.engine.data import make_dataset
        from bimapper.engine.evaluate import evaluate_checkpoint
        from bimapper.engine.predict import Predictor

        ckpt = self._checkpoint(cfgs)
        self.checkpoint = ckpt
        on_device = evaluate_checkpoint(ckpt, limit=4, device=self.device, precision="fp32")
        on_cpu = evaluate_checkpoint(ckpt, limit=4, device="cpu", precision="fp32")
        batch = collate([make_dataset(cfgs["synthetic"], "val")[0]])
        a = Predictor.from_checkpoint(ckpt, self.device, "fp32").forward(batch)["bev_logits"].cpu()
        b = Predictor.from_checkpoint(ckpt, "cpu", "fp32").forward(batch)["bev_logits"]
        diff, agree = float((a - b).abs().max()), float((a.argmax(1) == b.argmax(1)).float().mean())
        dmiou = abs(on_device["miou"] - on_cpu["miou"])
        if dmiou > 0.005 or agree < 0.999:
            raise BimapperError(f"device and CPU disagree: mIoU {on_device['miou']:.4f} vs {on_cpu['miou']:.4f}")
        return [
            {
                "what": f"{ckpt.name} evaluated on {self.device} and on the CPU (fp32, 4 samples)",
                "result": f"mIoU {100 * on_device['miou']:.2f} vs {100 * on_cpu['miou']:.2f}; max |logit diff| "
                f"{diff:.1e}, argmax agreement {100 * agree:.2f}%",
                "miou_device": on_device["miou"],
                "miou_cpu": on_cpu["miou"],
                "max_abs_logit_diff": diff,
            }
        ]

    def stage_latency(self, cfgs: dict[str, Config]) -> list[dict[str, Any]]:
        from bimapper.bench.latency import time_latency

        # a dry run times the memory's per-frame step instead of exporting (the export is tested elsewhere)
        backends = ("eager", "memory") if self.dry_run else ("eager", "memory", "compile", "onnxruntime")
        repeats, warmup = (2, 0) if self.dry_run else (10, 2)
        f = time_latency(None, str(self.checkpoint), repeats, warmup, 2, backends, device=self.device)
        eager = f["median_s"]["eager"]
        parts = [f"{name} {sec * 1e3:.1f} ms ({eager / sec:.2f}x)" for name, sec in f["median_s"].items()]
        parts += [f"{name} not run: {why}" for name, why in f["not_run"].items()]
        if "onnxruntime" in backends and "onnxruntime" not in f["median_s"]:
            raise BimapperError("onnxruntime did not run: " + "; ".join(parts))
        return [{"what": "batch-1 inference of that checkpoint", "result": "; ".join(parts), **f}]

    def stage_ddp(self, cfgs: dict[str, Config]) -> list[dict[str, Any]]:
        from lightning.pytorch.strategies import DDPStrategy

        from bimapper.engine import train

        backend = "gloo" if self.dry_run else "nccl"
        cfg = with_overrides(cfgs["synthetic"], ["train.epochs=1", "train.samples_per_epoch=4", "train.val_samples=2"])
        start = time.perf_counter()
        trainer, _ = train(
            cfg,
            self.work / "ddp-run",
            force=True,
            enable_progress_bar=False,
            strategy=DDPStrategy(process_group_backend=backend, find_unused_parameters=True),
            accelerator="cpu" if self.dry_run else "gpu",
        )
        steps = trainer.global_step
        return [
            {
                "what": f"single-process DDP ({backend}), one epoch",
                "result": f"{steps} steps in {time.perf_counter() - start:.1f} s",
                "steps": steps,
            }
        ]

    # ---- running ------------------------------------------------------------------------------------

    def run(self, stages: tuple[str, ...] = STAGES, echo: Callable[[str], None] = print) -> bool:
        """Prepare, then run ``stages``; fills :attr:`rows`; True when every stage passed."""
        if not self.dry_run and not torch.cuda.is_available():
            raise BimapperError("gpu-check: this torch sees no CUDA GPU (use --dry-run to run every stage on the CPU)")
        self.work.mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        cfgs = self.prepare()
        echo(f"prepared on the CPU in {time.perf_counter() - start:.0f} s")
        self.checkpoint: Path | None = None
        ok = True
        for stage in stages:
            start = time.perf_counter()
            try:
                with _limit(self.stage_limit_s * (2 if stage in ("eval", "latency") else 1) + _GRACE_S):
                    results = getattr(self, f"stage_{stage}")(cfgs)
                status = "ok"
            except Exception as exc:  # every failure is a row of the table, then a non-zero exit
                results = [{"what": stage, "result": f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}"}]
                status, ok = "FAILED", False
                traceback.print_exc()
            for r in results:
                self.rows.append({"stage": stage, "status": status, "seconds": time.perf_counter() - start, **r})
            echo(f"{stage}: {status} ({time.perf_counter() - start:.0f} s)")
        return ok

    def table(self) -> str:
        name = torch.cuda.get_device_name(0) if not self.dry_run else "CPU (dry run, tiny preset)"
        lines = [
            f"gpu-check on {name}, torch {torch.__version__}",
            "| stage | what | result | status | s |",
            "|---|---|---|---|---:|",
        ]
        lines += [
            f"| {r['stage']} | {r['what']} | {r['result']} | {r['status']} | {r['seconds']:.0f} |" for r in self.rows
        ]
        return "\n".join(lines)


def run_gpu_check(
    work: str | Path,
    dry_run: bool = False,
    steps: int | None = None,
    stage_limit_s: float = 60.0,
    stages: tuple[str, ...] = STAGES,
) -> tuple[bool, str, list[dict[str, Any]]]:
    """Run the check (see the module docstring); returns (all passed, the table, its rows)."""
    check = GpuCheck(Path(work), dry_run, steps if steps is not None else (2 if dry_run else 200), stage_limit_s)
    ok = check.run(stages)
    return ok, check.table(), check.rows
