"""Training steps on the real data path (``bimapper bench train``): where one step's time goes, and
two settings timed side by side.

A step here is what the engine's step is: the next batch from the training loader (the engine's
sampler, workers and collate), forward, every loss term of the epoch, backward, gradient clipping
at ``train.grad_clip``, and the optimiser step, under the precision the engine would use.

* :func:`profile_step`: median seconds of each part of the step over ``steps`` steps (forward parts
  by module hooks and by wrapping the LV stream's sampling functions; backward ops grouped by the
  autograd profiler).
* :func:`compare_settings`: two configs' steps alternated (A, B, A, B, ...), so a slow minute of a
  noisy machine hits both alike; medians and their ratio.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import torch

from bimapper.config import Config
from bimapper.data.batch import to_device
from bimapper.engine.data import BiMapperData
from bimapper.engine.module import build_train_model, make_optimizer
from bimapper.engine.speed import apply_speed_settings, compiled_step
from bimapper.losses import BiMapperLoss

__all__ = ["TrainSetup", "compare_settings", "profile_step"]

# forward parts: (label, module path); "other" is the rest of the forward
_PARTS = (
    ("GV encoder", "gv.encoder"),
    ("GV view transform + stream rest", "gv"),
    ("LV encoder", "lv.encoder"),
    ("LV U-Net", "lv.unet"),
    ("LV stream rest (ASL head, re-injection)", "lv"),
    ("fusion merge conv", "merge"),
    ("BEV decoder", "decoder"),
)
_LV_FUNCTIONS = (("LV IPM sampling", "ipm_images"), ("LV camera -> ego merge", "merge_to_ego"))


def _batches(cfg: Config) -> Iterator[dict]:
    """The engine's training batches, epoch after epoch (the sampler told each epoch, as Lightning does)."""
    data = BiMapperData(cfg)
    loader = data.train_dataloader()
    epoch = 0
    while True:
        loader.sampler.set_epoch(epoch)
        yield from loader
        epoch += 1


@dataclass
class TrainSetup:
    """One configuration's model, losses, optimiser and batch stream, ready to time steps."""

    cfg: Config
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))
    epoch: int = 0  # the AML schedule's epoch (the default: AML's start epoch, every term on)

    def __post_init__(self) -> None:
        apply_speed_settings(self.cfg)
        torch.manual_seed(self.cfg.seed)
        self.model = build_train_model(self.cfg).to(self.device).train()
        self.loss = BiMapperLoss(self.cfg)
        self.opt = make_optimizer(self.model, self.cfg)
        self.batches = _batches(self.cfg)
        self.epoch = self.epoch or self.cfg.model.aml.start_epoch
        from bimapper.engine.train import engine_precision

        bf16 = engine_precision(self.cfg, self.device.type) == "bf16-mixed"
        self.autocast = torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=bf16)
        self.forward_loss = compiled_step(self.cfg, self._forward_loss)

    def _forward_loss(self, batch: dict) -> torch.Tensor:
        return self.loss(self.model(batch), batch, self.epoch)["loss"]

    def _sync(self) -> None:
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)

    def step(self) -> dict[str, float]:
        """One training step; returns seconds per phase (``data``, ``forward_loss``, ``backward``,
        ``clip``, ``optimizer``, ``total``)."""
        times: dict[str, float] = {}
        start = last = time.perf_counter()

        def mark(name: str) -> None:
            nonlocal last
            self._sync()
            now = time.perf_counter()
            times[name] = now - last
            last = now

        batch = to_device(next(self.batches), self.device)
        mark("data")
        self.opt.zero_grad(set_to_none=True)
        with self.autocast:
            loss = self.forward_loss(batch)
        mark("forward_loss")
        loss.backward()
        mark("backward")
        if self.cfg.train.grad_clip:
            torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.train.grad_clip)
        mark("clip")
        self.opt.step()
        mark("optimizer")
        times["total"] = last - start
        return times


class _ForwardParts:
    """Wall time of named submodules' forwards and of the LV stream's sampling functions (CPU: every
    op is synchronous, so a forward hook pair brackets the module's own work)."""

    def __init__(self, model: torch.nn.Module) -> None:
        self.seconds: dict[str, float] = {}
        self.handles, self.patched = [], []
        modules = dict(model.named_modules())
        for label, path in _PARTS:
            if path in modules:
                self._hook(label, modules[path])
        import bimapper.models.lv as lv

        for label, name in _LV_FUNCTIONS:
            original = getattr(lv, name)
            setattr(lv, name, self._timed(label, original))
            self.patched.append((lv, name, original))

    def _timed(self, label: str, fn: Callable) -> Callable:
        def wrapper(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[label] = self.seconds.get(label, 0.0) + time.perf_counter() - start

        return wrapper

    def _hook(self, label: str, module: torch.nn.Module) -> None:
        starts: list[float] = []

        def pre(*_):
            starts.append(time.perf_counter())

        def post(*_):
            self.seconds[label] = self.seconds.get(label, 0.0) + time.perf_counter() - starts.pop()

        self.handles += [module.register_forward_pre_hook(pre), module.register_forward_hook(post)]

    def remove(self) -> None:
        for h in self.handles:
            h.remove()
        for owner, name, original in self.patched:
            setattr(owner, name, original)


def _exclusive(parts: dict[str, float]) -> dict[str, float]:
    """Nested parts made exclusive: a stream's total minus its encoder, U-Net and sampling functions."""
    out = dict(parts)
    gv = "GV view transform + stream rest"
    if gv in out:
        out[gv] -= out.get("GV encoder", 0.0)
    lv = "LV stream rest (ASL head, re-injection)"
    if lv in out:
        out[lv] -= sum(out.get(k, 0.0) for k in ("LV encoder", "LV U-Net", "LV IPM sampling", "LV camera -> ego merge"))
    return out


def profile_step(cfg: Config, steps: int = 8, warmup: int = 2, device: str = "cpu") -> dict:
    """Median seconds of every part of a training step of ``cfg`` (see the module docstring), the
    backward pass's ten most expensive op kinds, and samples per second."""
    setup = TrainSetup(cfg, torch.device(device))
    for _ in range(warmup):
        setup.step()
    rows: list[dict[str, float]] = []
    for _ in range(steps):
        parts = _ForwardParts(setup.model)
        try:
            phases = setup.step()
        finally:
            parts.remove()
        fwd = _exclusive(parts.seconds)
        loss_and_rest = phases["forward_loss"] - sum(fwd.values())
        rows.append({**{f"forward: {k}": v for k, v in fwd.items()}, "forward: rest + losses": loss_and_rest, **phases})
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        setup.step()
    backward_ops = sorted(
        (e for e in prof.key_averages() if "backward" in e.key.lower() and not e.key.startswith("autograd::")),
        key=lambda e: e.self_cpu_time_total,
        reverse=True,
    )[:10]
    median = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
    batch = cfg.train.batch_size
    return {
        "config": cfg.name,
        "batch_size": batch,
        "steps": steps,
        "median_s": median,
        "samples_per_s": batch / median["total"],
        "backward_ops_ms": {e.key: e.self_cpu_time_total / 1e3 for e in backward_ops},
    }


def compare_settings(cfg_a: Config, cfg_b: Config, steps: int = 20, warmup: int = 3, device: str = "cpu") -> dict:
    """Training steps of ``cfg_a`` and ``cfg_b`` alternated; median step seconds, samples/s and the
    speed ratio B / A (above 1: B trains faster)."""
    dev = torch.device(device)
    setups = {"A": TrainSetup(cfg_a, dev), "B": TrainSetup(cfg_b, dev)}
    times: dict[str, list[dict[str, float]]] = {"A": [], "B": []}
    warmup_s: dict[str, float] = {}
    for name, s in setups.items():
        apply_speed_settings(s.cfg)
        warm_start = time.perf_counter()
        for _ in range(warmup):
            s.step()
        warmup_s[name] = time.perf_counter() - warm_start
    for _ in range(steps):
        for name, s in setups.items():
            apply_speed_settings(s.cfg)  # thread settings belong to a setting
            times[name].append(s.step())
    out: dict = {"steps": steps, "warmup": warmup}
    for name in ("A", "B"):
        med = {k: statistics.median(t[k] for t in times[name]) for k in times[name][0]}
        out[name] = {
            "median_s": med,
            "samples_per_s": setups[name].cfg.train.batch_size / med["total"],
            "warmup_s": warmup_s[name],
        }
    out["speedup_b_over_a"] = out["B"]["samples_per_s"] / out["A"]["samples_per_s"]
    return out
