"""The Bi-Mapper network and its single-stream variants, built from a :class:`~bimapper.config.Config`.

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

No randomness beyond dropout in training mode, no state kept between calls.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from bimapper.config import Config
from bimapper.data.classes import ClassSet, get_class_set
from bimapper.errors import ConfigError
from bimapper.models.decoder import BEVDecoder
from bimapper.models.encoder import ConvBNReLU, ImageEncoder, normalise_images
from bimapper.models.gv import GVStream
from bimapper.models.lv import LVStream
from bimapper.registry import Registry
from bimapper.rigs import load_rig

__all__ = ["BiMapper", "MODELS", "build_model", "check_model_config", "aml_foreground"]


def aml_foreground(cfg: Config, classes: ClassSet) -> tuple[int, ...]:
    """Class channels that count as AML foreground (``model.aml.foreground`` or the class set's)."""
    names = cfg.model.aml.foreground
    if names is None:
        return classes.foreground
    try:
        return tuple(classes.index(n) for n in names)
    except ValueError as exc:
        raise ConfigError(f"model.aml.foreground: {exc}") from None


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
    """GV stream and/or LV stream -> fusion -> x2 -> BEV decoder (SPEC section 4)."""

    def __init__(self, cfg: Config, streams: tuple[str, ...] = ("gv", "lv")) -> None:
        super().__init__()
        check_model_config(cfg, streams)
        m = cfg.model
        self.classes = get_class_set(cfg.data.classes)
        self.grid = cfg.grid.build()
        rig = load_rig(cfg.data.rig)
        self.cameras = len(rig)
        self.streams = streams
        c, k = m.channels, self.classes.num_classes
        self.fusion = m.fusion
        if "gv" in streams:
            h, w = cfg.data.image_size_hw
            encoder = ImageEncoder(m.encoder, c, multiscale=False)
            self.gv = GVStream(encoder, self.cameras, (h // 16, w // 16), self.grid, m.gv)
        if "lv" in streams:
            teacher = aml_foreground(cfg, self.classes) if m.aml.lv_teacher == "asl" else None
            self.lv = LVStream(
                ImageEncoder(m.encoder, c, multiscale=True),
                self.cameras,
                cfg.camplane.ipm_grid(),
                cfg.camplane.asl_grid(),
                self.grid,
                c,
                k if m.asl.enabled else 0,
                m.lv,
                teacher,
            )
        concat = m.fusion.mode == "concat" and len(streams) == 2
        self.merge = ConvBNReLU(2 * c if concat else c, c, kernel=1)
        self.decoder = BEVDecoder(c, k, m.decoder)
        self.aml_on = m.aml.mode != "off"
        if self.aml_on:
            self.aml_gv_head = nn.Conv2d(c, 2, 1)
            self.aml_lv_head = nn.Conv2d(c, 2, 1)

    def forward(self, batch: dict) -> dict[str, torch.Tensor]:
        out: dict[str, torch.Tensor] = {}
        feats = []
        if "gv" in self.streams:
            out["gv_bev"] = self.gv(normalise_images(batch["images"]))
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
        x = F.interpolate(self.merge(x), size=self.grid.shape, mode="bilinear", align_corners=False)
        out["bev_logits"] = self.decoder(x)
        if self.aml_on:
            out["aml_gv_logits"] = self.aml_gv_head(out["gv_bev"])
            out["aml_lv_logits"] = self.aml_lv_head(out["lv_bev"])
        return out


MODELS: Registry = Registry("model")
MODELS.register("bimapper", lambda cfg: BiMapper(cfg, ("gv", "lv")))
MODELS.register("gv_only", lambda cfg: BiMapper(cfg, ("gv",)))
MODELS.register("lv_only", lambda cfg: BiMapper(cfg, ("lv",)))


def build_model(cfg: Config) -> nn.Module:
    """The registered model ``cfg.model.name`` for this config (on the CPU; move it with ``.to``)."""
    try:
        factory = MODELS.get(cfg.model.name)
    except ConfigError as exc:
        raise ConfigError(f"model.name: {exc}") from None
    return factory(cfg)
