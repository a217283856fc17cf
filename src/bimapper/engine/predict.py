"""Inference as a library: :class:`Predictor` runs a trained checkpoint on a batch, or on a user's own
images and calibration (``bimapper predict``, the demo's panel, ``viz prediction``, evaluation).

    >>> predictor = Predictor.from_checkpoint("runs/demo/checkpoints/last.ckpt")
    >>> result = predictor.predict(images, load_rig("my-car.json"))   # images: N x (H, W, 3) RGB uint8
    >>> result.index.shape, result.probs.shape                        # (Y, X), (K, Y, X)
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from bimapper.config import Config
from bimapper.data.batch import check_calibration, to_device
from bimapper.data.classes import ClassSet, get_class_set
from bimapper.data.images import read_rgb
from bimapper.deploy.sequence import RecordedDrive
from bimapper.deploy.slots import SlotMap, remap_cameras
from bimapper.engine.module import BiMapperTask
from bimapper.errors import ConfigError
from bimapper.geometry import BEVGrid
from bimapper.rigs import Rig
from bimapper.viz.gt import colour_index

__all__ = ["PRECISIONS", "Prediction", "Predictor"]

PRECISIONS = ("auto", "bf16", "fp32")


@dataclass(frozen=True)
class Prediction:
    """One BEV map on the model's grid (ego frame, row = y index, column = x index).

    ``probs (K, Y, X)`` float32 softmax over the class channels of ``classes``; ``index (Y, X)`` uint8
    the most probable class; ``vectors``: the map as polylines (ego frame, metres; the vectoriser on
    the per-channel sigmoid probabilities, HDMapNet-protocol class sets only; docs/MODEL.md).
    """

    probs: np.ndarray
    index: np.ndarray
    classes: ClassSet
    grid: BEVGrid
    vectors: tuple = ()

    def save(self, out: str | Path) -> list[Path]:
        """Write ``bev_probs.npy`` (float16), ``bev_index.npy``, ``bev.png`` (registry colours, rows
        flipped so ego left is up) and, for the HDMapNet protocol, ``vectors.geojson``
        (:mod:`bimapper.vectors.geojson`) into folder ``out``; returns the paths."""
        out = Path(out)
        if out.exists() and not out.is_dir():
            raise ConfigError(f"--out: {out} is a file, expected a folder")
        out.mkdir(parents=True, exist_ok=True)
        paths = [out / "bev_probs.npy", out / "bev_index.npy", out / "bev.png"]
        np.save(paths[0], self.probs.astype(np.float16))
        np.save(paths[1], self.index)
        rgb = colour_index(self.index, self.classes)[::-1]
        cv2.imwrite(str(paths[2]), cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR))
        if self.classes.protocol == "hdmapnet":
            from bimapper.vectors.geojson import write_geojson

            paths.append(write_geojson(out / "vectors.geojson", list(self.vectors), self.classes))
        return paths


class Predictor:
    """A trained model with its config and the rig it was trained for, ready for inference.

    ``forward(batch)`` is the one "eval mode, no grad, on the model's device" forward every caller
    uses; ``predict(images, rig)`` checks the rig against the trained one, resizes the images to the
    model input and rescales K with them. ``precision``: ``auto`` runs bf16 autocast on a GPU (as
    training does) and fp32 elsewhere; ``bf16`` / ``fp32`` force one.
    """

    def __init__(self, model: torch.nn.Module, cfg: Config, rig: Rig, precision: str = "auto") -> None:
        if precision not in PRECISIONS:
            raise ConfigError(f"precision: '{precision}' is not one of {', '.join(PRECISIONS)}")
        self.model, self.cfg, self.rig = model.eval(), cfg, rig
        self.classes = get_class_set(cfg.data.classes)
        self.grid = cfg.grid.build()
        self.precision = precision

    @classmethod
    def from_checkpoint(
        cls, path: str | Path, device: str | torch.device = "cpu", precision: str = "auto"
    ) -> Predictor:
        """Load ``path`` (weights, config and the rig stored in it; no other file is read) onto ``device``."""
        try:
            device = torch.device(device)
        except RuntimeError as exc:
            raise ConfigError(f"--device: '{device}' is not a torch device ({exc})") from None
        if device.type == "cuda" and not torch.cuda.is_available():
            raise ConfigError(f"--device: '{device}' asked for, but this torch sees no CUDA GPU (use --device cpu)")
        task = BiMapperTask.from_checkpoint(str(path))
        return cls(task.model.to(device), task.cfg, task.rig, precision)

    @property
    def device(self) -> torch.device:
        return next(self.model.parameters()).device

    @property
    def autocast_dtype(self) -> torch.dtype | None:
        """bf16 where the forward runs under autocast, else None (fp32)."""
        if self.precision == "bf16" or (self.precision == "auto" and self.device.type == "cuda"):
            return torch.bfloat16
        return None

    def forward(self, batch: dict, memory: dict | None = None) -> dict[str, torch.Tensor]:
        """The model's outputs for a collated ``batch`` (moved to the model's device); logits are
        returned in fp32 also under bf16 autocast. A temporal model (``model.temporal``) also returns
        ``out["memory"]``: pass it as ``memory`` with the next frame to stream (a new scene restarts)."""
        self.model.eval()
        images = batch["images"]
        check_calibration(images.shape[0], images.shape[1], batch["intrinsics"], batch["ego_T_cam"])
        dtype = self.autocast_dtype
        with torch.no_grad(), torch.autocast(self.device.type, dtype=dtype or torch.float32, enabled=dtype is not None):
            out = (
                self.model(to_device(batch, self.device), memory)
                if self.model.temporal
                else self.model(to_device(batch, self.device))
            )
        return {k: v.float() if isinstance(v, torch.Tensor) and v.is_floating_point() else v for k, v in out.items()}

    def check_rig(self, rig: Rig, slots: SlotMap | None = None) -> tuple[Rig, list[int]]:
        """The rig the model sees and, per model slot, which of ``rig``'s cameras feeds it.

        Without ``slots`` the cameras must be the trained rig's (count, names, order); with a
        camera-slot map (:mod:`bimapper.deploy.slots`) any rig whose cameras cover every slot."""
        return remap_cameras(rig, self.rig, slots)

    def batch(self, images: Sequence[np.ndarray], rig: Rig, slots: SlotMap | None = None) -> dict:
        """A one-sample batch from N ``(H, W, 3)`` uint8 RGB images taken with ``rig`` (at its image size),
        one per camera of ``rig`` in its order; ``slots`` maps them onto the model's camera slots."""
        model_rig, index = self.check_rig(rig, slots)
        if len(images) != len(rig):
            raise ConfigError(f"images: {len(images)} given for {len(rig)} cameras ({', '.join(rig.camera_names)})")
        h, w = rig.image_size_hw
        size_hw = tuple(self.cfg.data.image_size_hw)
        chw = []
        for name, img in zip(rig.camera_names, images, strict=True):
            if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
                raise ConfigError(f"images: {name} must be (H, W, 3) uint8 RGB, got {img.shape} {img.dtype}")
            if img.shape[:2] != (h, w):
                raise ConfigError(f"images: {name} is {img.shape[1]} x {img.shape[0]}, the calibration says {w} x {h}")
            if img.shape[:2] != size_hw:
                img = cv2.resize(img, size_hw[::-1], interpolation=cv2.INTER_AREA)
            chw.append(img.transpose(2, 0, 1))
        model_rig = model_rig.resized(size_hw)
        return {
            "images": torch.from_numpy(np.stack([chw[i] for i in index]))[None],
            "intrinsics": model_rig.intrinsics()[None],
            "ego_T_cam": model_rig.ego_T_cam()[None],
            "ego_pose": torch.eye(4, dtype=torch.float64)[None],
        }

    def prediction(self, out: dict) -> Prediction:
        """The :class:`Prediction` of the first item of a forward's outputs."""
        logits = out["bev_logits"][0].float()
        probs = logits.softmax(0).cpu().numpy()
        vectors: tuple = ()
        if self.classes.protocol == "hdmapnet":
            from bimapper.vectors import HEAD_KEYS, predicted_polylines

            heads = {k: out[k][0].float().cpu().numpy() for k in HEAD_KEYS if k in out} or None
            sig = torch.sigmoid(logits).cpu().numpy()
            vectors = tuple(predicted_polylines(sig, self.grid, self.classes, heads, self.cfg.model.vector))
        return Prediction(probs, probs.argmax(0).astype(np.uint8), self.classes, self.grid, vectors)

    def stream(self, batches) -> Iterator[Prediction]:
        """One :class:`Prediction` per collated one-sample batch, in order, a temporal model's memory
        carried from each to the next (a batch that is not the next frame of the same scene restarts it)."""
        memory = None
        for batch in batches:
            out = self.forward(batch, memory)
            memory = out.get("memory")
            yield self.prediction(out)

    def stream_scene(self, split: str, scene: int) -> Iterator[tuple[int, Prediction]]:
        """(frame, prediction) over every frame of ``scene`` of ``split`` of the checkpoint's own dataset."""
        from bimapper.data.batch import collate
        from bimapper.engine.data import make_dataset, scene_lengths

        lengths = scene_lengths(self.cfg, split)
        if not 0 <= scene < len(lengths):
            raise ConfigError(f"--scene {scene}: {split} has scenes 0..{len(lengths) - 1}")
        start = sum(lengths[:scene])
        ds = make_dataset(self.cfg, split)
        batches = (collate([ds[start + f]]) for f in range(lengths[scene]))
        yield from enumerate(self.stream(batches))

    def stream_drive(self, drive: RecordedDrive, slots: SlotMap | None = None) -> Iterator[tuple[int, Prediction]]:
        """(frame, prediction) over a user's recorded drive (:mod:`bimapper.deploy.sequence`), in file
        order, each frame's images read as it comes and its ``global_T_ego`` as the batch's ego pose."""
        self.check_rig(drive.rig, slots)

        def batches() -> Iterator[dict]:
            for k, frame in enumerate(drive.frames):
                batch = self.batch([read_rgb(p, "image") for p in frame.images], drive.rig, slots)
                batch["ego_pose"] = torch.from_numpy(frame.global_T_ego)[None]
                batch["meta"] = [
                    {"dataset": "drive", "scene": str(drive.path), "frame": k, "timestamp": frame.timestamp}
                ]
                yield batch

        yield from enumerate(self.stream(batches()))

    def predict(self, images: Sequence[np.ndarray], rig: Rig, slots: SlotMap | None = None) -> Prediction:
        """The BEV map of N ``(H, W, 3)`` uint8 RGB images in ``rig``'s camera order (``slots``: see :meth:`batch`)."""
        return self.prediction(self.forward(self.batch(images, rig, slots)))

    def predict_files(self, paths: Sequence[str | Path], rig: Rig, slots: SlotMap | None = None) -> Prediction:
        """:meth:`predict` on image files (errors name the file that cannot be read)."""
        self.check_rig(rig, slots)
        if len(paths) != len(rig):
            raise ConfigError(f"images: {len(paths)} files for {len(rig)} cameras ({', '.join(rig.camera_names)})")
        return self.predict([read_rgb(Path(p), "image") for p in paths], rig, slots)
