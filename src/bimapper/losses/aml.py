"""Asynchronous mutual learning: the schedule and the mutual losses between the streams.

Each stream has a 2-channel foreground/background head on its ego features. A *teacher* map is
always detached. LV teaches GV from epoch 0; GV also teaches LV from ``start_epoch`` (0-based) in
the asynchronous mode (paper Table 5 and section III-D).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from bimapper.config import AMLConfig

__all__ = ["aml_schedule", "mutual_loss", "aml_losses"]


def aml_schedule(epoch: int, mode: str, start_epoch: int) -> tuple[float, float]:
    """Weights ``(lv_teaches_gv, gv_teaches_lv)`` at a 0-based epoch: a pure function of its inputs."""
    if mode == "off":
        return 0.0, 0.0
    if mode == "lv_teacher":
        return 1.0, 0.0
    if mode == "gv_teacher":
        return 0.0, 1.0
    if mode == "synchronous":
        return 1.0, 1.0
    if mode == "asynchronous":
        return 1.0, 1.0 if epoch >= start_epoch else 0.0
    raise ValueError(f"model.aml.mode: unknown mode '{mode}'")


def mutual_loss(student_logits: torch.Tensor, teacher_probs: torch.Tensor, kind: str = "ce") -> torch.Tensor:
    """Loss of a student head against a (detached) teacher.

    Args:
        student_logits: ``(B, 2, Y, X)`` background/foreground logits.
        teacher_probs: ``(B, 2, Y, X)`` teacher probabilities (detached here again).
        kind: ``ce`` against the teacher's hard mask (paper best), ``kl`` / ``l2`` against its soft
            probabilities, ``reference`` the released code's form: BCE-with-logits applied to the
            student's softmax outputs against the teacher's hard mask (teacher probability > 0.5).
    Returns:
        scalar, mean over cells.
    """
    teacher = teacher_probs.detach()
    if kind == "ce":
        return F.cross_entropy(student_logits, teacher.argmax(dim=1))
    if kind == "kl":
        log_student = F.log_softmax(student_logits, dim=1)
        return (teacher * (torch.log(teacher.clamp_min(1e-8)) - log_student)).sum(dim=1).mean()
    if kind == "l2":
        return F.mse_loss(student_logits.softmax(dim=1), teacher)
    if kind == "reference":
        return F.binary_cross_entropy_with_logits(student_logits.softmax(dim=1), (teacher > 0.5).to(teacher.dtype))
    raise ValueError(f"model.aml.loss: unknown kind '{kind}'")


def aml_losses(outputs: dict[str, torch.Tensor], epoch: int, cfg: AMLConfig) -> dict[str, torch.Tensor]:
    """``{"aml_lv_to_gv", "aml_gv_to_lv"}`` weighted by the schedule (terms with weight 0 are omitted)."""
    w_lv_gv, w_gv_lv = aml_schedule(epoch, cfg.mode, cfg.start_epoch)
    losses: dict[str, torch.Tensor] = {}
    if w_lv_gv:
        if cfg.lv_teacher == "asl":
            p = outputs["lv_asl_fg_prob"]
            teacher = torch.cat([1 - p, p], dim=1)
        else:
            teacher = outputs["aml_lv_logits"].softmax(dim=1)
        losses["aml_lv_to_gv"] = w_lv_gv * mutual_loss(outputs["aml_gv_logits"], teacher, cfg.loss)
    if w_gv_lv:
        teacher = outputs["aml_gv_logits"].softmax(dim=1)
        losses["aml_gv_to_lv"] = w_gv_lv * mutual_loss(outputs["aml_lv_logits"], teacher, cfg.loss)
    return losses
