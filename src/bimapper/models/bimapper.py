"""The Bi-Mapper network and its single-stream variants, composed by :func:`build_model`.

``forward(batch) -> dict`` (batch schema of docs/conventions.md):

| key | shape | present |
|---|---|---|
| ``bev_logits`` | ``(B, K, Y, X)`` | always |
| ``gv_bev`` | ``(B, C, Y/2, X/2)`` GV ego features | GV stream |
| ``lv_bev`` | ``(B, C, Y/2, X/2)`` LV ego features (0 where no camera sees) | LV stream |
| ``lv_seen`` | ``(B, Y/2, X/2)`` bool, some camera plane covers the cell | LV stream |
| ``camplane_logits`` | ``(B, N, K, Xc/4, Zc/4)`` ASL logits | LV stream, ASL on |
| ``aml_gv_logits`` / ``aml_lv_logits`` | ``(B, 2, Y/2, X/2)`` foreground/background | AML on |
| ``lv_asl_fg_prob`` | ``(B, 1, Y/2, X/2)`` merged ASL foreground probability | ``aml.lv_teacher: asl`` |
| ``embedding`` | ``(B, E, Y, X)`` HDMapNet instance embedding | ``model.vector`` on |
| ``direction_logits`` | ``(B, D + 1, Y, X)`` direction bins (0: no line) | ``model.vector`` on |
| ``memory`` | the state to carry (dict) | ``model.temporal`` on |

No randomness beyond dropout in training mode, no state kept between calls.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from bimapper.config import Config, FusionConfig
from bimapper.data.classes import get_class_set
from bimapper.errors import ConfigError
from bimapper.geometry import BEVGrid
from bimapper.geometry.bev_warp import flat_relative_pose
from bimapper.models.decoder import BEVDecoder
from bimapper.models.encoder import ConvBNReLU
from bimapper.models.streams import GV_STREAMS, LV_STREAMS, aml_foreground, build_stream
from bimapper.registry import Registry
from bimapper.rigs import Rig, load_rig

__all__ = ["BiMapper", "MODELS", "ModelSpec", "build_model", "check_model_config", "aml_foreground"]


@dataclass(frozen=True)
class ModelSpec:
    """A registered ``model.name``: which streams it is composed of, and for a baseline the GV stream
    kind it is (``model.gv.kind`` may then be left at its default or name the same kind)."""

    streams: tuple[str, ...]
    gv_kind: str | None = None


MODELS: Registry[ModelSpec] = Registry("model")
MODELS.register("bimapper", ModelSpec(("gv", "lv")))
MODELS.register("gv_only", ModelSpec(("gv",)))
MODELS.register("lv_only", ModelSpec(("lv",)))
# the paper's Table 1 baselines: a baseline view transform in the GV slot, alone (no AML)
MODELS.register("ipm_cb", ModelSpec(("gv",), "ipm"))
MODELS.register("vpn", ModelSpec(("gv",), "vpn"))
MODELS.register("hdmapnet", ModelSpec(("gv",), "hdmapnet"))
MODELS.register("lss", ModelSpec(("gv",), "lss"))
MODELS.register("bevformer", ModelSpec(("gv",), "bevformer"))


def gv_kind(cfg: Config, spec: ModelSpec) -> str:
    """The GV stream kind of ``cfg``'s model: the baseline's own, or ``model.gv.kind``."""
    kind = cfg.model.gv.kind
    if spec.gv_kind is None:
        return kind
    if kind not in ("mlp", spec.gv_kind):
        raise ConfigError(
            f"model.gv.kind: model '{cfg.model.name}' is the '{spec.gv_kind}' view transform, got '{kind}' "
            f"(for another GV stream use model.name=gv_only or bimapper with model.gv.kind={kind})"
        )
    return spec.gv_kind


def check_model_config(cfg: Config, streams: tuple[str, ...]) -> None:
    """Size rules and switch combinations, with errors naming the config key."""
    h, w = cfg.data.image_size_hw
    if "gv" in streams and (h % 32 or w % 32):
        raise ConfigError(f"data.image_size_hw: sides must be divisible by 32 (encoder stride), got {[h, w]}")
    xi, zi = cfg.camplane.ipm_shape
    if "lv" in streams:
        if xi % 32 or zi % 32:
            raise ConfigError(f"camplane.ipm_shape: sides must be divisible by 32 (encoder stride), got {[xi, zi]}")
        if tuple(cfg.camplane.asl_shape) != (xi // 4, zi // 4):
            raise ConfigError(
                f"camplane.asl_shape: must be camplane.ipm_shape / 4 = {[xi // 4, zi // 4]} (LV features at 1/4), "
                f"got {list(cfg.camplane.asl_shape)}"
            )
    aml = cfg.model.aml
    if aml.mode != "off" and streams != ("gv", "lv"):
        raise ConfigError(f"model.aml.mode: '{aml.mode}' needs both streams; model '{cfg.model.name}' has {streams}")
    if aml.mode != "off" and aml.lv_teacher == "asl" and not cfg.model.asl.enabled:
        raise ConfigError("model.aml.lv_teacher: 'asl' needs model.asl.enabled = true")
    if aml.mode != "off":
        aml_foreground(cfg, get_class_set(cfg.data.classes))  # names must exist in the class set
    if cfg.model.channels < 1:
        raise ConfigError(f"model.channels: must be positive, got {cfg.model.channels}")


class BiMapper(nn.Module):
    """GV stream and/or LV stream -> fusion -> x2 -> BEV decoder (SPEC section 4), from injected parts.

    Args:
        grid: the output BEV grid ``(Y, X)``.
        gv, lv: the streams (either may be None, not both); see :mod:`bimapper.models.streams`.
        fusion: how two streams' ego features combine (weighted sum or concatenation).
        merge: ``(B, C or 2C, Y/2, X/2) -> (B, C, Y/2, X/2)`` after the fusion.
        decoder: ``(B, C, Y, X) -> (B, K, Y, X)`` logits.
        aml_heads: the GV and LV foreground/background heads of AML, or None when AML is off.
    """

    def __init__(
        self,
        grid: BEVGrid,
        gv: nn.Module | None,
        lv: nn.Module | None,
        fusion: FusionConfig,
        merge: nn.Module,
        decoder: nn.Module,
        aml_heads: tuple[nn.Module, nn.Module] | None = None,
        memory: nn.Module | None = None,
        max_jump_m: float = 15.0,
        vector_heads: nn.Module | None = None,
        max_gap_s: float = 1.5,
    ) -> None:
        super().__init__()
        assert gv is not None or lv is not None, "a model needs at least one stream"
        self.grid = grid
        self.streams = tuple(name for name, s in (("gv", gv), ("lv", lv)) if s is not None)
        if gv is not None:
            self.gv = gv
        if lv is not None:
            self.lv = lv
        self.fusion = fusion
        self.merge = merge
        self.decoder = decoder
        self.aml_on = aml_heads is not None
        if aml_heads is not None:
            self.aml_gv_head, self.aml_lv_head = aml_heads
        self.temporal = memory is not None
        if memory is not None:
            self.memory, self.max_jump_m, self.max_gap_s = memory, max_jump_m, max_gap_s
        self.vector_on = vector_heads is not None
        if vector_heads is not None:
            self.vector_heads = vector_heads

    def _remember(self, x: torch.Tensor, batch: dict, memory: dict | None) -> tuple[torch.Tensor, dict]:
        """``x`` fused with the carried ``memory`` (``{"state", "pose", "keys"}`` of the previous step,
        or None); returns the features the decoder reads and the memory to carry. A slot restarts where its sample is
        not the next frame of the same scene, the ego jumped more than ``max_jump_m``, or more than
        ``max_gap_s`` seconds passed between the two samples' ``meta["timestamp"]`` (where both have one)."""
        b = x.shape[0]
        metas = batch.get("meta") or [{}] * b
        keys = [(m.get("dataset"), m.get("split"), m.get("scene"), m.get("frame"), m.get("timestamp")) for m in metas]
        pose = batch["ego_pose"]
        if memory is None or memory["state"].shape[0] != b:
            state = self.memory(x, None, None)
        else:
            rel = flat_relative_pose(memory["pose"], pose)
            jump = torch.linalg.norm(rel[:, :2, 2], dim=1) > self.max_jump_m
            follows = torch.tensor(
                [
                    k[3] is not None
                    and p[:3] == k[:3]
                    and p[3] is not None
                    and k[3] == p[3] + 1
                    and (k[4] is None or p[4] is None or 0 <= k[4] - p[4] <= self.max_gap_s)
                    for k, p in zip(keys, memory["keys"], strict=True)
                ],
                device=x.device,
            )
            state = self.memory(x, memory["state"], rel.to(x.device), ~follows | jump.to(x.device))
        return self.memory.read(x, state), {"state": state, "pose": pose, "keys": keys}

    def forward(self, batch: dict, memory: dict | None = None) -> dict[str, torch.Tensor]:
        """Outputs of one batch; with ``model.temporal`` also ``out["memory"]``, the state to pass as
        ``memory`` with the next batch (the same slots one frame later)."""
        out, x = self._fused(batch)
        if self.temporal:
            x, out["memory"] = self._remember(x, batch, memory)
        return self._decoded(out, x)

    def step(
        self, batch: dict, state: torch.Tensor, prev_T_cur: torch.Tensor, reset: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """One streaming step with the state as a tensor (the ONNX export's form): ``(bev_logits, new
        state)`` from the previous ``state (B, C, Y/2, X/2)``, ``prev_T_cur (B, 3, 3)`` and ``reset (B,)``
        (true: start afresh; for the first frame pass zeros and true)."""
        out, x = self._fused(batch)
        state = self.memory(x, state, prev_T_cur, reset)
        return self._decoded(out, self.memory.read(x, state))["bev_logits"], state

    def _fused(self, batch: dict) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        out: dict[str, torch.Tensor] = {}
        feats = []
        if "gv" in self.streams:
            out["gv_bev"] = self.gv(batch)
            feats.append(out["gv_bev"])
        if "lv" in self.streams:
            out.update(self.lv(batch))
            feats.append(out["lv_bev"])
        if len(feats) == 2 and self.fusion.mode == "concat":
            x = torch.cat(feats, dim=1)
        elif len(feats) == 2:
            x = self.fusion.gv_weight * feats[0] + self.fusion.lv_weight * feats[1]
        else:
            x = feats[0]
        return out, self.merge(x)

    def _decoded(self, out: dict[str, torch.Tensor], x: torch.Tensor) -> dict[str, torch.Tensor]:
        x = F.interpolate(x, size=self.grid.shape, mode="bilinear", align_corners=False)
        x1, x3 = self.decoder.trunk(x)
        out["bev_logits"] = self.decoder.up(x1, x3, self.grid.shape)
        if self.vector_on:
            out.update(self.vector_heads(x1, x3, self.grid.shape))
        if self.aml_on:
            out["aml_gv_logits"] = self.aml_gv_head(out["gv_bev"])
            out["aml_lv_logits"] = self.aml_lv_head(out["lv_bev"])
        return out


def build_model(cfg: Config, rig: Rig | None = None) -> BiMapper:
    """The model ``cfg.model.name``, composed from its registered parts (on the CPU; move it with ``.to``).

    The only place that composes a network. The camera count comes from ``rig`` (a checkpoint's
    stored rig on load), or from ``data.rig`` when no rig is given.
    """
    try:
        spec = MODELS.get(cfg.model.name)
    except ConfigError as exc:
        raise ConfigError(f"model.name: {exc}") from None
    check_model_config(cfg, spec.streams)
    m = cfg.model
    cameras = len(rig if rig is not None else load_rig(cfg.data.rig))
    classes = get_class_set(cfg.data.classes)
    # built in this order (GV, LV, merge, decoder, AML heads): it fixes the random initialisation
    gv = (
        build_stream(GV_STREAMS, gv_kind(cfg, spec), "model.gv.kind", cfg, cameras, classes)
        if "gv" in spec.streams
        else None
    )
    lv = build_stream(LV_STREAMS, m.lv.kind, "model.lv.kind", cfg, cameras, classes) if "lv" in spec.streams else None
    c = m.channels
    concat = m.fusion.mode == "concat" and len(spec.streams) == 2
    merge = ConvBNReLU(2 * c if concat else c, c, kernel=1)
    decoder = BEVDecoder(c, classes.num_classes, m.decoder)
    heads = (nn.Conv2d(c, 2, 1), nn.Conv2d(c, 2, 1)) if m.aml.mode != "off" else None
    memory = None
    if m.temporal.enabled:  # built last: a model without memory initialises exactly as before
        from bimapper.models.temporal import BEVMemory

        memory = BEVMemory(c, cfg.grid.build().scaled(2), m.temporal.kind, m.temporal.residual)
    vector_heads = None
    if m.vector.enabled:  # after the memory, for the same reason
        from bimapper.models.vector_heads import VectorHeads

        vector_heads = VectorHeads(m.decoder, m.vector)
    return BiMapper(
        cfg.grid.build(),
        gv,
        lv,
        m.fusion,
        merge,
        decoder,
        heads,
        memory,
        m.temporal.max_jump_m,
        vector_heads,
        m.temporal.max_gap_s,
    )
