"""ONNX export of a trained checkpoint, and an onnxruntime predictor for the exported file.

The graph's inputs are the images and the calibration, so one file serves any rig with the model's
camera count (give another vehicle's cameras through a camera-slot map, :mod:`bimapper.deploy.slots`):

| input | shape | dtype |
|---|---|---|
| ``images`` | ``(B, N, 3, H, W)`` RGB at the model's input size | uint8 (normalised inside) |
| ``intrinsics`` | ``(B, N, 3, 3)`` K for that image size | float32 |
| ``ego_T_cam`` | ``(B, N, 4, 4)`` camera -> ego | float32 |

and its output ``bev_logits (B, K, Y, X)`` float32 on the model's BEV grid; a model with HDMapNet's
vector heads (``model.vector``) also outputs ``embedding (B, E, Y, X)`` and ``direction_logits
(B, D + 1, Y, X)``, which :meth:`OnnxPredictor.vectors` post-processes in numpy exactly as the
PyTorch path does (a streaming export carries the BEV logits and the state only). The file's
metadata (``bimapper`` key, JSON) holds the camera slots, input size, class names and grid.
Needs the ``deploy`` extra (onnx, onnxscript, onnxruntime).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from bimapper.config.typed import to_data
from bimapper.data.batch import check_calibration
from bimapper.errors import BimapperError, ConfigError

__all__ = [
    "ExportModule",
    "StreamingExportModule",
    "STREAM_INPUTS",
    "export_onnx",
    "export_predictor",
    "example_inputs",
    "onnx_metadata",
    "OnnxPredictor",
    "INPUT_NAMES",
    "OPSET",
]

INPUT_NAMES = ("images", "intrinsics", "ego_T_cam")
VECTOR_OUTPUTS = ("embedding", "direction_logits")  # a model with the vector heads (model.vector)
STREAM_INPUTS = ("state", "prev_T_cur", "reset")  # a temporal model's extra inputs (its output: "new_state")
OPSET = 18


def _require(module: str) -> Any:
    try:
        return __import__(module)
    except ImportError:
        raise BimapperError(
            f"ONNX export / inference needs the '{module}' package: pip install 'bimapper[deploy]' "
            "(onnx, onnxscript, onnxruntime)"
        ) from None


class ExportModule(nn.Module):
    """The model as a function of (images, intrinsics, ego_T_cam) -> bev_logits, for export."""

    def __init__(self, model: nn.Module) -> None:
        super().__init__()
        self.model = model.eval()

    def forward(self, images: torch.Tensor, intrinsics: torch.Tensor, ego_T_cam: torch.Tensor):
        batch = {"images": images, "intrinsics": intrinsics, "ego_T_cam": ego_T_cam}
        out = self.model(batch)
        if getattr(self.model, "vector_on", False):
            return out["bev_logits"].float(), out["embedding"].float(), out["direction_logits"].float()
        return out["bev_logits"].float()


class StreamingExportModule(nn.Module):
    """A temporal model as one streaming step, state in and new_state out: (images, intrinsics, ego_T_cam,
    state ``(B, C, Y/2, X/2)``, prev_T_cur ``(B, 3, 3)`` float64 ground-plane pose of this frame in the
    previous one, reset ``(B,)`` float, 1 = start afresh) -> (bev_logits, new_state)."""

    def __init__(self, model: nn.Module) -> None:
        super().__init__()
        self.model = model.eval()

    def forward(self, images, intrinsics, ego_T_cam, state, prev_T_cur, reset):
        batch = {"images": images, "intrinsics": intrinsics, "ego_T_cam": ego_T_cam}
        logits, new_state = self.model.step(batch, state, prev_T_cur, reset > 0.5)
        return logits.float(), new_state


def state_shape(predictor: Any) -> tuple[int, int, int]:
    """A temporal model's state ``(C, Y/2, X/2)`` (the memory's grid)."""
    mem = predictor.model.memory
    return (mem.channels, *mem.grid.shape)


def example_inputs(predictor: Any, batch_size: int = 1) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Inputs of the trained rig at the model size: grey images, the rig's K and extrinsics."""
    h, w = predictor.cfg.data.image_size_hw
    rig = predictor.rig.resized((h, w))
    n = len(rig)
    images = torch.full((batch_size, n, 3, h, w), 128, dtype=torch.uint8)
    k = rig.intrinsics().expand(batch_size, n, 3, 3).contiguous()
    e = rig.ego_T_cam().expand(batch_size, n, 4, 4).contiguous()
    return images, k, e


def onnx_metadata(predictor: Any) -> dict[str, Any]:
    """What a runtime needs to feed the graph: camera slots, input size, classes, grid, source config."""
    return {
        "format": "bimapper-onnx-1",
        "model": predictor.cfg.model.name,
        "camera_slots": list(predictor.rig.camera_names),
        "image_size_hw": list(predictor.cfg.data.image_size_hw),
        "classes": list(predictor.classes.names),
        "class_set": predictor.classes.name,
        "grid": predictor.grid.to_dict(),
        "inputs": list(INPUT_NAMES),
        "output": "bev_logits",
        "trained_rig": predictor.rig.to_dict(),
        **(
            {"vector_heads": to_data(predictor.cfg.model.vector), "outputs": ["bev_logits", *VECTOR_OUTPUTS]}
            if getattr(predictor.model, "vector_on", False) and not getattr(predictor.model, "temporal", False)
            else {}
        ),
        **(
            {
                "temporal": True,
                "stream_inputs": list(STREAM_INPUTS),
                "state_shape": list(state_shape(predictor)),
                "max_jump_m": predictor.cfg.model.temporal.max_jump_m,
            }
            if getattr(predictor.model, "temporal", False)
            else {}
        ),
    }


def export_onnx(checkpoint: str | Path, out: str | Path, opset: int = OPSET) -> Path:
    """Export ``checkpoint`` to ``out`` (ONNX, batch axis dynamic); returns the path."""
    from bimapper.engine.predict import Predictor

    out = Path(out)
    if out.is_dir():
        raise ConfigError(f"--out: {out} is a folder, expected a file name such as model.onnx")
    return export_predictor(Predictor.from_checkpoint(checkpoint, "cpu", "fp32"), out, opset)


def export_predictor(predictor: Any, out: str | Path, opset: int = OPSET) -> Path:
    """Export a :class:`~bimapper.engine.predict.Predictor`'s model (on the CPU, fp32) to ``out``."""
    onnx = _require("onnx")
    _require("onnxscript")
    out = Path(out)
    inputs = example_inputs(predictor, 2)
    batch = torch.export.Dim("batch", min=1, max=64)
    names, outputs = list(INPUT_NAMES), ["bev_logits"]
    if getattr(predictor.model, "temporal", False):  # one streaming step: state in, state out
        module: nn.Module = StreamingExportModule(predictor.model).eval()
        state = torch.zeros(2, *state_shape(predictor))
        inputs = (*inputs, state, torch.eye(3, dtype=torch.float64).expand(2, 3, 3).contiguous(), torch.ones(2))
        names, outputs = names + list(STREAM_INPUTS), outputs + ["new_state"]
    else:
        module = ExportModule(predictor.model).eval()
        if getattr(predictor.model, "vector_on", False):
            outputs = outputs + list(VECTOR_OUTPUTS)
    dynamic = {name: {0: batch} for name in names}
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    with torch.no_grad(), warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*axis name.*")  # one dynamic axis shared by three inputs
        program = torch.onnx.export(
            module,
            inputs,
            dynamic_shapes=dynamic,
            input_names=names,
            output_names=outputs,
            opset_version=opset,
            dynamo=True,
            external_data=False,
            verbose=False,
        )
        program.save(str(tmp))
    model = onnx.load(str(tmp))
    entry = model.metadata_props.add()
    entry.key, entry.value = "bimapper", json.dumps(onnx_metadata(predictor))
    onnx.save(model, str(tmp))
    tmp.replace(out)
    return out


class OnnxPredictor:
    """An exported file run by onnxruntime (CPU by default): :meth:`logits` on numpy inputs."""

    def __init__(self, path: str | Path, threads: int | None = None, providers: list[str] | None = None) -> None:
        ort = _require("onnxruntime")
        path = Path(path)
        if not path.is_file():
            raise BimapperError(f"ONNX model {path} does not exist")
        options = ort.SessionOptions()
        if threads:
            options.intra_op_num_threads = threads
            options.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(path), options, providers=providers or ["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            raise BimapperError(f"{path} cannot be loaded by onnxruntime: {str(exc).splitlines()[0][:300]}") from None
        meta = self.session.get_modelmeta().custom_metadata_map.get("bimapper")
        if meta is None:
            raise BimapperError(f"{path} is not a bimapper ONNX export (no 'bimapper' metadata)")
        self.meta = json.loads(meta)

    def _camera_feed(self, images: np.ndarray, intrinsics: np.ndarray, ego_T_cam: np.ndarray) -> dict:
        """The graph's camera inputs, checked: uint8 images ``(B, N, 3, H, W)`` and their calibration."""
        n, (h, w) = len(self.meta["camera_slots"]), self.meta["image_size_hw"]
        if images.dtype != np.uint8 or images.ndim != 5 or images.shape[1:] != (n, 3, h, w):
            raise ConfigError(f"images: expected uint8 (B, {n}, 3, {h}, {w}), got {images.dtype} {images.shape}")
        check_calibration(images.shape[0], n, intrinsics, ego_T_cam)
        return {
            "images": images,
            "intrinsics": np.asarray(intrinsics, np.float32),
            "ego_T_cam": np.asarray(ego_T_cam, np.float32),
        }

    def logits(self, images: np.ndarray, intrinsics: np.ndarray, ego_T_cam: np.ndarray) -> np.ndarray:
        """``(B, K, Y, X)`` float32 for uint8 images ``(B, N, 3, H, W)`` and float32 calibration."""
        if self.meta.get("temporal"):
            raise ConfigError("OnnxPredictor.logits: this export streams (model.temporal); use step with its state")
        return self.session.run(["bev_logits"], self._camera_feed(images, intrinsics, ego_T_cam))[0]

    def step(self, images, intrinsics, ego_T_cam, state, prev_T_cur, reset) -> tuple[np.ndarray, np.ndarray]:
        """A temporal export's streaming step: ``(bev_logits, new state)`` (see StreamingExportModule)."""
        if not self.meta.get("temporal"):
            raise ConfigError("OnnxPredictor.step: this export has no memory (model.temporal was off); use logits")
        feed = {
            **self._camera_feed(images, intrinsics, ego_T_cam),
            "state": np.asarray(state, np.float32),
            "prev_T_cur": np.asarray(prev_T_cur, np.float64),
            "reset": np.asarray(reset, np.float32),
        }
        logits, new_state = self.session.run(["bev_logits", "new_state"], feed)
        return logits, new_state

    def outputs(self, images: np.ndarray, intrinsics: np.ndarray, ego_T_cam: np.ndarray) -> dict[str, np.ndarray]:
        """Every output of a single-frame export by name (``bev_logits`` and, with the vector heads,
        ``embedding`` and ``direction_logits``)."""
        if self.meta.get("temporal"):
            raise ConfigError("OnnxPredictor.outputs: this export streams (model.temporal); use step with its state")
        names = self.meta.get("outputs", ["bev_logits"])
        return dict(zip(names, self.session.run(names, self._camera_feed(images, intrinsics, ego_T_cam)), strict=True))

    def vectors(self, images: np.ndarray, intrinsics: np.ndarray, ego_T_cam: np.ndarray) -> list[list]:
        """The map of each batch item as polylines (ego frame, metres): onnxruntime's outputs, then the
        post-processing in numpy (no torch), the same as ``bimapper predict``: the vector heads' where the
        export has them, else the vectoriser."""
        from bimapper.config import VectorHeadConfig, from_data
        from bimapper.data.classes import CLASS_SETS, get_class_set
        from bimapper.geometry import BEVGrid
        from bimapper.vectors import HEAD_KEYS, predicted_polylines

        grid = BEVGrid(**self.meta["grid"])
        name = self.meta.get("class_set") or next(  # exports before the class-set name: by the channel names
            (k for k, c in CLASS_SETS.items() if list(c.names) == self.meta["classes"]), None
        )
        if name is None:
            raise BimapperError(f"ONNX metadata: no class set has the channels {self.meta['classes']}")
        classes = get_class_set(name)
        out = self.outputs(images, intrinsics, ego_T_cam)
        head_cfg = from_data(VectorHeadConfig, self.meta["vector_heads"]) if "vector_heads" in self.meta else None
        probs = 1.0 / (1.0 + np.exp(-out["bev_logits"].astype(np.float64)))
        return [
            predicted_polylines(
                p.astype(np.float32),
                grid,
                classes,
                {k: out[k][b] for k in HEAD_KEYS if k in out} or None,
                head_cfg,
            )
            for b, p in enumerate(probs)
        ]
