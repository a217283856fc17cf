"""``bimapper bench`` as one library call: :func:`run_benchmark` runs one benchmark of a config and
returns its report text and its figures (what ``--json`` writes)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from bimapper.config import Config, with_overrides
from bimapper.engine.speed import torch_threads
from bimapper.machine import cpu_model

__all__ = ["BenchOptions", "run_benchmark", "BENCHMARKS"]


@dataclass(frozen=True)
class BenchOptions:
    """The knobs of ``bimapper bench`` (its flags)."""

    device: str = "cpu"
    threads: int = 2
    batch_size: int = 1
    repeats: int = 10
    warmup: int = 2
    train: bool = True
    workers: int = 2
    split: str = "train"
    trunks: tuple[str, ...] = ("efficientnet_b0", "regnetx_004", "regnetx_002")
    checkpoint: str | None = None  # 'latency': a trained checkpoint instead of the config's random weights
    backends: tuple[str, ...] = ("eager", "memory", "compile", "onnxruntime")  # 'latency'
    compare: tuple[str, ...] = ()  # 'train': overrides of setting B (A is the config as given)
    onnx: str | None = None  # 'latency': time this exported file (of the checkpoint) instead of exporting it


def run_benchmark(what: str, cfg: Config, opt: BenchOptions) -> tuple[str, dict]:
    """Run benchmark ``what`` (one of :data:`BENCHMARKS`) of ``cfg``; returns (report text, figures)."""
    with torch_threads(opt.threads):  # restored after: the process's setting is the caller's
        return _RUNNERS[what](cfg, opt)


def _model(cfg: Config, opt: BenchOptions) -> tuple[str, dict]:
    from bimapper.bench.model import model_report, time_model

    cfg = with_overrides(cfg, ["model.encoder.pretrained=false"])  # sizes and timings do not depend on weights
    report = model_report(cfg)
    lines = [
        f"config '{cfg.name}', model '{cfg.model.name}', torch {torch.__version__}, {cpu_model()}, "
        f"{opt.threads} threads, device {opt.device}",
        f"{'module':<28}{'parameters':>14}{'GMAC/sample':>14}",
    ]
    for name, count in report["parameters"]:
        macs = report["macs"].get(name, 0.0)
        lines.append(f"{name:<28}{count / 1e6:>13.3f}M{macs / 1e9:>14.3f}")
    lines.append(
        f"{'total (trainable)':<28}{report['total_parameters'] / 1e6:>13.3f}M{report['macs']['total'] / 1e9:>14.3f}"
    )
    timing = time_model(cfg, opt.device, opt.batch_size, opt.repeats, opt.warmup, train=opt.train)
    line = f"batch {opt.batch_size}: forward median {timing['forward_s'] * 1e3:.1f} ms"
    if "train_step_s" in timing:
        line += f", training step median {timing['train_step_s'] * 1e3:.1f} ms"
    lines.append(line + f" (median of {opt.repeats} after {opt.warmup} warm-up)")
    figures = {
        "threads": opt.threads,
        "device": opt.device,
        **timing,
        "total_parameters": report["total_parameters"],
        "macs": report["macs"]["total"],
    }
    return "\n".join(lines), figures


def _trunk(cfg: Config, opt: BenchOptions) -> tuple[str, dict]:
    from bimapper.bench.model import time_trunks

    batch = max(opt.batch_size, 1)
    rows = time_trunks(cfg, list(opt.trunks), batch, opt.repeats, opt.warmup)
    h, w = cfg.data.image_size_hw
    lines = [
        f"bare timm trunks, forward + backward of batch {batch} x the rig's cameras at {h} x {w}, "
        f"channels-last, {opt.threads} threads (median of {opt.repeats}, timed alternately):"
    ]
    for row in rows:
        lines.append(f"{row['trunk']:<28}{row['parameters'] / 1e6:>9.2f}M{row['step_s'] * 1e3:>10.1f} ms")
    return "\n".join(lines), {"threads": opt.threads, "trunks": rows}


def _synthetic(cfg: Config, opt: BenchOptions) -> tuple[str, dict]:
    from bimapper.bench.synthetic import time_synthetic

    with torch_threads(1):
        figures = time_synthetic(cfg, samples=opt.repeats, warmup=max(opt.warmup, 1))
    h, w = cfg.data.image_size_hw
    realism = cfg.data.synthetic.realism
    world = "realistic" if realism.any() else "flat"
    if realism.any() and not all(getattr(realism, k) for k in realism.SWITCHES):
        world += f" ({', '.join(k for k in realism.SWITCHES if getattr(realism, k))})"
    text = (
        f"synthetic world ({world}), rig {cfg.data.rig}, {w} x {h} px, supersample {cfg.data.synthetic.supersample}, "
        f"one core: {figures['sample_s'] * 1e3:.1f} ms per sample (median of {opt.repeats}), "
        f"{figures['samples_per_s']:.1f} samples/s; mean {figures['mean_sample_s'] * 1e3:.1f} ms, "
        f"{figures['mean_samples_per_s']:.1f} samples/s (with the ground-texture rebuilds)"
    )
    return text, {"image_size_hw": [h, w], **figures}


def _gt(cfg: Config, opt: BenchOptions) -> tuple[str, dict]:
    from bimapper.bench.gt import time_gt

    f = time_gt(cfg)
    text = (
        f"ground truth (BEV {cfg.grid.build().shape} + {cfg.camplane.asl_grid().shape} planes of rig {cfg.data.rig}), "
        f"town of {f['records']} map records, {f['samples']} samples, one thread: indexed {f['indexed_ms']:.1f} ms, "
        f"scanning {f['scan_ms']:.1f} ms per sample (medians), {f['speedup']:.1f}x; identical rasters and plane "
        f"targets in {f['identical']} of {f['samples']} samples; "
        f"BEV raster alone: indexed {f['bev_indexed_ms']:.1f} ms, "
        f"scanning {f['bev_scan_ms']:.1f} ms, {f['bev_speedup']:.1f}x"
    )
    return text, f


def _loader(cfg: Config, opt: BenchOptions) -> tuple[str, dict]:
    from bimapper.bench.loader import time_loader

    f = time_loader(cfg, opt.split, workers=opt.workers, batch_size=max(opt.batch_size, 1))
    h, w = f["image_size_hw"]
    text = (
        f"{f['dataset']} {opt.split} ({f['samples']} samples, {f['cameras']} x 3 x {h} x {w}): ground-truth cache "
        f"preparation {f['gt_prepare_s'] * 1e3:.1f} ms per sample (median, one process); loading with cached ground "
        f"truth, {f['workers']} workers, batch {f['batch_size']}: {f['samples_per_s']:.1f} samples/s "
        f"({f['timed_samples']} samples timed)"
    )
    return text, f


def _latency(cfg: Config, opt: BenchOptions) -> tuple[str, dict]:
    from bimapper.bench.latency import time_latency

    f = time_latency(
        None if opt.checkpoint else cfg,
        opt.checkpoint,
        opt.repeats,
        opt.warmup,
        opt.threads,
        opt.backends,
        onnx=opt.onnx,
    )
    h, w = f["image_size_hw"]
    source = f"checkpoint {f['checkpoint']}" if f["checkpoint"] else f"config '{f['config']}' (random weights)"
    eager = f["median_s"]["eager"]
    lines = [
        f"batch-1 inference latency of {f['model']} from {source}: {f['cameras']} x {h} x {w} images, "
        f"{f['threads']} threads, torch {f['torch']}, median of {f['repeats']} (backends timed alternately):",
        f"{'backend':<14}{'median ms':>11}{'vs eager':>10}{'max |logit diff|':>18}",
    ]
    for name, sec in f["median_s"].items():
        diff = f["max_abs_diff_vs_eager"].get(name)
        shown = f"{diff:>18.2e}" if diff is not None else f"{'(other model)':>18}"
        streamed = f.get("max_abs_diff_vs_streaming_step", {}).get(name)
        if streamed is not None:  # a streaming export: parity with PyTorch's streaming step, not eager's
            shown = f"{streamed:>10.2e} vs step"
        lines.append(f"{name:<14}{sec * 1e3:>11.1f}{eager / sec:>9.2f}x{shown}")
    for name, why in f["not_run"].items():
        lines.append(f"{name:<14} not run: {why}")
    if "memory_cost" in f:
        lines.append(
            f"the BEV memory ({'the model' if f['model_temporal'] else 'added to the model'}, one streaming step "
            f"per frame) costs {100 * f['memory_cost']:+.1f}% per frame against eager single-frame"
        )
    return "\n".join(lines), f


def _train(cfg: Config, opt: BenchOptions) -> tuple[str, dict]:
    from bimapper.bench.train import compare_settings, profile_step

    if cfg.train.threads is None:
        cfg = with_overrides(cfg, [f"train.threads={opt.threads}"])
    head = (
        f"training steps of '{cfg.name}' ({cfg.model.name}, batch {cfg.train.batch_size}, {cfg.train.num_workers} "
        f"loader workers) on the real data path, torch {torch.__version__}, {cpu_model()}, device {opt.device}"
    )
    if not opt.compare:
        f = profile_step(cfg, opt.repeats, opt.warmup, opt.device)
        total = f["median_s"]["total"]
        lines = [head + f", median of {opt.repeats} steps after {opt.warmup}:", f"{'part':<48}{'ms':>9}{'share':>8}"]
        for part, sec in f["median_s"].items():
            if part != "total" and part != "forward_loss":
                lines.append(f"{part:<48}{sec * 1e3:>9.1f}{100 * sec / total:>7.1f}%")
        lines.append(f"{'step (sum of the medians differs a little)':<48}{total * 1e3:>9.1f}")
        lines.append(f"{f['samples_per_s']:.2f} samples/s; backward ops (self CPU time of one profiled step):")
        lines += [f"  {name:<46}{ms:>9.1f}" for name, ms in f["backward_ops_ms"].items()]
        return "\n".join(lines), f
    f = compare_settings(cfg, with_overrides(cfg, list(opt.compare)), opt.repeats, opt.warmup, opt.device)
    lines = [head + f"; A = as given, B = A + {' '.join(opt.compare)}; {opt.repeats} steps each, alternated:"]
    for name in ("A", "B"):
        m = f[name]["median_s"]
        lines.append(
            f"{name}: step {m['total'] * 1e3:.1f} ms median (data {m['data'] * 1e3:.1f}, forward + losses "
            f"{m['forward_loss'] * 1e3:.1f}, backward {m['backward'] * 1e3:.1f}, "
            f"optimiser {m['optimizer'] * 1e3:.1f}), "
            f"{f[name]['samples_per_s']:.2f} samples/s; warm-up {f[name]['warmup_s']:.1f} s"
        )
    lines.append(f"B / A: {f['speedup_b_over_a']:.2f}x samples/s")
    return "\n".join(lines), f


_RUNNERS = {
    "latency": _latency,
    "model": _model,
    "trunk": _trunk,
    "synthetic": _synthetic,
    "gt": _gt,
    "loader": _loader,
    "train": _train,
}
BENCHMARKS = tuple(_RUNNERS)
"""The benchmarks ``bimapper bench`` runs (its first argument)."""
