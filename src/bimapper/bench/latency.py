"""Batch-1 inference latency of one model in PyTorch eager, ``torch.compile`` and onnxruntime, timed
alternately in one process (``bimapper bench latency``, docs/PERFORMANCE.md); ``memory``: the same
model's per-frame cost with the BEV memory (``model.temporal``, a streaming step with the state
carried) beside its single-frame eager cost, so the memory's price per frame is a ratio of two
medians from one run.

The model is a checkpoint's, or built from a config with random weights (latency does not depend on
the weights). Every backend gets the same inputs (grey images, the trained rig's calibration); the
report also gives each backend's largest logit difference from eager.
"""

from __future__ import annotations

import functools
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from bimapper.config import Config, with_overrides
from bimapper.deploy.onnx_export import ExportModule, example_inputs
from bimapper.engine.speed import torch_threads
from bimapper.errors import ConfigError

__all__ = ["BACKENDS", "time_latency"]

BACKENDS = ("eager", "memory", "compile", "onnxruntime")


def _memory_pair(predictor):
    """(single-frame model, the same model with the BEV memory), sharing every other weight: a model
    without memory gets one (random memory weights; latency does not depend on them), a temporal
    model gives its memory-less twin."""
    from bimapper.models import build_model

    cfg, rig, model = predictor.cfg, predictor.rig, predictor.model
    flag = not getattr(model, "temporal", False)
    other = build_model(with_overrides(cfg, [f"model.temporal.enabled={str(flag).lower()}"]), rig).to(
        next(model.parameters()).device
    )
    other.load_state_dict(model.state_dict(), strict=False)  # the memory's weights exist on one side only
    other.eval()
    return (model, other) if flag else (other, model)


def _onnx_streaming(session, predictor, feed) -> tuple[Callable[[], np.ndarray], float]:
    """A temporal export's streaming step on the camera inputs ``feed`` (numpy) as a runner (state
    carried frame to frame, no ego motion, as the ``memory`` backend), and its largest logit
    difference from PyTorch's streaming step (:class:`StreamingExportModule` of the CPU
    ``predictor``) on the first frame from the zero state."""
    from bimapper.deploy.onnx_export import StreamingExportModule, state_shape

    zeros = np.zeros((1, *state_shape(predictor)), np.float32)
    pose, reset = np.eye(3)[None], np.zeros(1, np.float32)
    module = StreamingExportModule(predictor.model).eval()
    with torch.no_grad():
        ref, _ = module(*map(torch.from_numpy, (*feed, zeros, pose, reset)))
    first, _ = session.step(*feed, zeros, pose, reset)
    carried = {"state": zeros}

    def run() -> np.ndarray:
        logits, carried["state"] = session.step(*feed, carried["state"], pose, reset)
        return logits

    return run, float(np.abs(first - ref.float().numpy()).max())


def _predictor(cfg: Config | None, checkpoint: str | None, device: str = "cpu"):
    from bimapper.engine.predict import Predictor
    from bimapper.models import build_model
    from bimapper.rigs import load_rig

    if checkpoint:
        return Predictor.from_checkpoint(checkpoint, device, "fp32")
    assert cfg is not None
    cfg = with_overrides(cfg, ["model.encoder.pretrained=false"])
    rig = load_rig(cfg.data.rig)
    return Predictor(build_model(cfg, rig).to(device), cfg, rig, "fp32")


def time_latency(
    cfg: Config | None = None,
    checkpoint: str | None = None,
    repeats: int = 10,
    warmup: int = 2,
    threads: int = 2,
    backends: tuple[str, ...] = BACKENDS,
    device: str = "cpu",
    onnx: str | None = None,
) -> dict:
    """Median seconds per batch-1 forward of each backend (and why a backend could not run), fp32, on
    ``device`` (on a GPU onnxruntime uses its CUDA provider when installed, else the CPU, as noted)."""
    unknown = sorted(set(backends) - set(BACKENDS))
    if unknown:
        raise ConfigError(f"--backends: {unknown} unknown; backends: {', '.join(BACKENDS)}")
    with torch_threads(threads):  # restored after: the process's setting is the caller's
        return _latency(cfg, checkpoint, repeats, warmup, threads, backends, device, onnx)


def _latency(
    cfg: Config | None,
    checkpoint: str | None,
    repeats: int,
    warmup: int,
    threads: int,
    backends: tuple[str, ...],
    device: str,
    onnx: str | None,
) -> dict:
    predictor = _predictor(cfg, checkpoint, device)
    plain, with_memory = _memory_pair(predictor) if "memory" in backends else (predictor.model, None)
    module = ExportModule(plain).eval()
    inputs = tuple(t.to(device) for t in example_inputs(predictor, 1))
    sync = torch.cuda.synchronize if torch.device(device).type == "cuda" else (lambda: None)

    def numpy(t: torch.Tensor) -> np.ndarray:
        sync()
        return t.float().cpu().numpy()

    with torch.no_grad():
        reference = numpy(module(*inputs))
    runners: dict[str, Callable[[], np.ndarray]] = {}
    notes: dict[str, str] = {}
    setup_s: dict[str, float] = {}

    def eager() -> np.ndarray:
        with torch.no_grad():
            return numpy(module(*inputs))

    runners["eager"] = eager
    diffs_skip = set()
    stream_diffs: dict[str, float] = {}  # streaming backends' parity with PyTorch's streaming step
    if with_memory is not None:  # one streaming step per frame: warp the carried state, fuse, decode
        batch = dict(zip(("images", "intrinsics", "ego_T_cam"), inputs, strict=True))
        mem = with_memory.memory
        carried = {"state": torch.zeros(1, mem.channels, *mem.grid.shape, device=device)}
        pose = torch.eye(3, dtype=torch.float64, device=device)[None]
        keep = torch.zeros(1, dtype=torch.bool, device=device)

        def streamed() -> np.ndarray:
            with torch.no_grad():
                logits, carried["state"] = with_memory.step(batch, carried["state"], pose, keep)
                return numpy(logits)

        runners["memory"] = streamed
        diffs_skip.add("memory")  # another model (the memory changes the map): no parity to report
    if "compile" in backends:
        start = time.perf_counter()
        try:
            compiled = torch.compile(module)
            with torch.no_grad():
                compiled(*inputs)

            def run_compiled() -> np.ndarray:
                with torch.no_grad():
                    return numpy(compiled(*inputs))

            runners["compile"] = run_compiled
            setup_s["compile"] = time.perf_counter() - start
        except Exception as exc:  # inductor needs a C++ compiler on the CPU; say why it did not run
            notes["compile"] = f"{type(exc).__name__}: {str(exc).strip().splitlines()[0][:200] if str(exc) else ''}"
    tmp = tempfile.TemporaryDirectory()
    if "onnxruntime" in backends:
        start = time.perf_counter()
        try:
            from bimapper.deploy.onnx_export import OnnxPredictor, export_predictor

            @functools.cache
            def on_cpu():  # the export traces, and a streaming step's parity runs, on the CPU: the same weights
                if torch.device(device).type == "cpu":
                    return predictor
                cpu_predictor = _predictor(cfg, checkpoint)
                cpu_predictor.model.load_state_dict(predictor.model.state_dict())
                return cpu_predictor

            if onnx:  # an export of this checkpoint made before (its parity is still checked below)
                path = Path(onnx)
            else:
                path = export_predictor(on_cpu(), Path(tmp.name) / "model.onnx")
            providers = ["CPUExecutionProvider"]
            if torch.device(device).type == "cuda":
                import onnxruntime as ort

                if "CUDAExecutionProvider" in ort.get_available_providers():
                    providers.insert(0, "CUDAExecutionProvider")
                else:
                    notes["onnxruntime provider"] = "CUDAExecutionProvider not installed: ran on the CPU"
            session = OnnxPredictor(path, threads=threads, providers=providers)
            feed = [t.cpu().numpy() for t in inputs]
            if session.meta.get("temporal"):  # a streaming export: its step, checked against PyTorch's step
                runners["onnxruntime"], stream_diffs["onnxruntime"] = _onnx_streaming(session, on_cpu(), feed)
                diffs_skip.add("onnxruntime")
            else:
                runners["onnxruntime"] = lambda: session.logits(*feed)
            setup_s["onnxruntime"] = time.perf_counter() - start
        except Exception as exc:
            notes["onnxruntime"] = f"{type(exc).__name__}: {str(exc).strip().splitlines()[0][:200] if str(exc) else ''}"
    times: dict[str, list[float]] = {name: [] for name in runners}
    diffs = {name: float(np.abs(run() - reference).max()) for name, run in runners.items() if name not in diffs_skip}
    for i in range(warmup + repeats):
        for name, run in runners.items():  # alternately, so drifting machine load hits every backend alike
            start = time.perf_counter()
            run()
            if i >= warmup:
                times[name].append(time.perf_counter() - start)
    tmp.cleanup()
    h, w = predictor.cfg.data.image_size_hw
    return {
        "model": predictor.cfg.model.name,
        "model_temporal": bool(getattr(predictor.model, "temporal", False)),
        "config": predictor.cfg.name,
        "checkpoint": checkpoint or "",
        "cameras": len(predictor.rig),
        "image_size_hw": [h, w],
        "threads": threads,
        "repeats": repeats,
        "torch": torch.__version__,
        "device": device,
        "median_s": {name: statistics.median(v) for name, v in times.items()},
        **(
            {"memory_cost": statistics.median(times["memory"]) / statistics.median(times["eager"]) - 1}
            if "memory" in times
            else {}
        ),
        "max_abs_diff_vs_eager": diffs,
        **({"max_abs_diff_vs_streaming_step": stream_diffs} if stream_diffs else {}),
        "setup_s": setup_s,
        "not_run": notes,
    }
