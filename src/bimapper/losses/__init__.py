"""Losses: BEV BCE, the Across-Space Loss and asynchronous mutual learning, combined per config."""

from __future__ import annotations

import torch

from bimapper.config import Config
from bimapper.data.classes import get_class_set
from bimapper.errors import ConfigError
from bimapper.losses.aml import aml_losses, aml_schedule, mutual_loss
from bimapper.losses.terms import asl_loss, bev_bce
from bimapper.losses.vector import direction_loss, discriminative_loss

__all__ = ["BiMapperLoss", "aml_losses", "aml_schedule", "asl_loss", "bev_bce", "bev_pos_weights", "mutual_loss"]


def bev_pos_weights(cfg: Config) -> float | list[float]:
    """The BCE pos_weight of every BEV channel: ``loss.bev_pos_weight``, with the per-class overrides
    of ``loss.bev_class_pos_weight`` (class names of the configured class set)."""
    lc = cfg.loss
    if not lc.bev_class_pos_weight:
        return lc.bev_pos_weight
    names = get_class_set(cfg.data.classes).names
    unknown = sorted(set(lc.bev_class_pos_weight) - set(names))
    if unknown:
        raise ConfigError(f"loss.bev_class_pos_weight: unknown class(es) {unknown}; classes: {', '.join(names)}")
    return [lc.bev_class_pos_weight.get(n, lc.bev_pos_weight) for n in names]


class BiMapperLoss:
    """Every loss term by name plus ``loss``, their weighted sum (SPEC section 5), built once from a config.

    ``loss(outputs, batch, epoch)`` with ``epoch`` 0-based (the AML schedule). Terms: ``bev`` always;
    ``asl`` when the model has camera-plane logits and the batch has targets; ``aml_lv_to_gv`` /
    ``aml_gv_to_lv`` per the AML schedule at ``epoch``; ``embed_var`` / ``embed_dist`` /
    ``embed_reg`` / ``direction`` when the model has the vector heads (HDMapNet's losses,
    :mod:`bimapper.losses.vector`) and the batch has their targets.
    """

    def __init__(self, cfg: Config) -> None:
        self.pos_weight = bev_pos_weights(cfg)
        self.loss_cfg = cfg.loss
        self.aml_cfg = cfg.model.aml
        self.vector_cfg = cfg.model.vector
        self.foreground = get_class_set(cfg.data.classes).scored

    def __call__(self, outputs: dict[str, torch.Tensor], batch: dict, epoch: int) -> dict[str, torch.Tensor]:
        lc = self.loss_cfg
        terms = {"bev": bev_bce(outputs["bev_logits"], batch["bev_gt"], batch.get("bev_valid"), self.pos_weight)}
        total = terms["bev"]
        if "camplane_logits" in outputs and "camplane_gt" in batch:
            terms["asl"] = asl_loss(
                outputs["camplane_logits"],
                batch["camplane_gt"],
                batch.get("camplane_valid"),
                lc.asl_type,
                lc.bev_pos_weight,
            )
            total = total + lc.asl_weight * terms["asl"]
        if "aml_gv_logits" in outputs:
            for name, value in aml_losses(outputs, epoch, self.aml_cfg).items():
                terms[name] = value
                total = total + lc.aml_weight * value
        if "embedding" in outputs and "bev_instance" in batch:
            vc = self.vector_cfg
            embed = discriminative_loss(
                outputs["embedding"],
                batch["bev_instance"],
                batch["bev_gt"].argmax(1),
                self.foreground,
                vc.delta_v,
                vc.delta_d,
            )
            terms["direction"] = direction_loss(outputs["direction_logits"], batch["bev_direction"])
            total = total + lc.direction_weight * terms["direction"]
            for name, weight in (
                ("var", lc.embed_var_weight),
                ("dist", lc.embed_dist_weight),
                ("reg", lc.embed_reg_weight),
            ):
                terms[f"embed_{name}"] = embed[name]
                total = total + weight * embed[name]
        terms["loss"] = total
        return terms
