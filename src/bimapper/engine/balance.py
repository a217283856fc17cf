"""How much each stream weighs at the fusion input of a trained two-stream model.

Bi-Mapper fuses ``gv_weight * gv_bev + lv_weight * lv_bev`` (SPEC section 4) with fixed weights, on
features whose scale each stream learns freely; so the weights alone do not say which stream the
decoder sees. This measures it: over the ego-BEV cells that some camera's LV plane covers, the RMS
of each stream's features, the ratio of the weighted RMS (GV over LV: above 1 the GV term dominates
the sum) and the mean cosine similarity of the two feature vectors per cell; and what the model's
mIoU becomes with either stream's features zeroed at the fusion input (which stream it relies on).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import Any

import torch

from bimapper.config import Config
from bimapper.data.batch import collate
from bimapper.data.classes import get_class_set
from bimapper.engine.data import make_dataset
from bimapper.engine.evaluate import accumulate, view_transform
from bimapper.engine.predict import Predictor
from bimapper.errors import ConfigError
from bimapper.metrics import BEVMetrics

__all__ = ["fusion_balance", "spread_indices", "stream_balance", "stream_dropped"]


def stream_balance(outputs: Iterable[dict[str, torch.Tensor]], gv_weight: float, lv_weight: float) -> dict[str, float]:
    """Balance of ``gv_bev`` against ``lv_bev`` over model ``outputs`` (each ``(B, C, Y/2, X/2)``).

    Cells where ``lv_bev`` is 0 in every channel (no camera's LV plane reaches them) are left out.
    Returns ``gv_rms``, ``lv_rms`` (over every channel of the covered cells), ``weighted_ratio``
    (``gv_weight * gv_rms / (lv_weight * lv_rms)``), ``cosine`` (mean over covered cells) and ``cells``.
    """
    sq_gv = sq_lv = cos_sum = 0.0
    cells = values = 0
    for out in outputs:
        gv, lv = out["gv_bev"].float(), out["lv_bev"].float()
        assert gv.shape == lv.shape and gv.ndim == 4, f"gv_bev {tuple(gv.shape)} vs lv_bev {tuple(lv.shape)}"
        seen = lv.abs().amax(1) > 0  # (B, Y/2, X/2)
        gv_cells, lv_cells = gv.permute(0, 2, 3, 1)[seen], lv.permute(0, 2, 3, 1)[seen]  # (M, C)
        sq_gv += gv_cells.pow(2).sum().item()
        sq_lv += lv_cells.pow(2).sum().item()
        cos_sum += torch.nn.functional.cosine_similarity(gv_cells, lv_cells, dim=1).sum().item()
        cells += gv_cells.shape[0]
        values += gv_cells.numel()
    if cells == 0:
        raise ConfigError("fusion balance: no BEV cell is covered by the LV stream in these samples")
    gv_rms, lv_rms = (sq_gv / values) ** 0.5, (sq_lv / values) ** 0.5
    ratio = gv_weight * gv_rms / (lv_weight * lv_rms) if lv_weight * lv_rms > 0 else float("inf")
    return {"gv_rms": gv_rms, "lv_rms": lv_rms, "weighted_ratio": ratio, "cosine": cos_sum / cells, "cells": cells}


def spread_indices(total: int, n: int | None) -> list[int]:
    """``n`` indices spread evenly over ``range(total)``, first and last included (None or n >= total: all)."""
    if n is None or n >= total:
        return list(range(total))
    return sorted({round(k * (total - 1) / max(n - 1, 1)) for k in range(n)})


@contextmanager
def stream_dropped(model: torch.nn.Module, stream: str) -> Iterator[None]:
    """Within the block, ``model``'s ``stream`` (``gv`` or ``lv``) feeds zeros to the fusion.

    A forward hook replaces the stream's ego features (``gv_bev`` / ``lv_bev``) by zeros of their shape;
    with a weighted sum this is that stream's weight set to 0."""

    def zero(module: torch.nn.Module, args: tuple, output: Any) -> Any:
        if isinstance(output, dict):
            return {**output, "lv_bev": torch.zeros_like(output["lv_bev"])}
        return torch.zeros_like(output)

    handle = getattr(model, stream).register_forward_hook(zero)
    try:
        yield
    finally:
        handle.remove()


def fusion_balance(
    predictor: Predictor, cfg: Config | None = None, split: str = "val", samples: int | None = None, batch_size: int = 4
) -> dict[str, Any]:
    """:func:`stream_balance` of ``predictor``'s model on ``split``, and the model's mIoU there as trained
    (``miou``) and with each stream's features zeroed at the fusion input (``miou_without_gv``,
    ``miou_without_lv``; IoU by the class set's protocol, no Chamfer).

    ``samples``: that many samples spread evenly over the split (None: all of it). ``cfg`` (default the
    predictor's own) names the dataset. A concatenating fusion is measured with weights 1 / 1 (the
    merge convolution then weighs the streams, which the RMS does not see)."""
    cfg = cfg or predictor.cfg
    m = cfg.model
    if tuple(getattr(predictor.model, "streams", ())) != ("gv", "lv"):
        raise ConfigError(f"model.name: '{m.name}' has no two streams to fuse (fusion balance needs GV and LV)")
    concat = m.fusion.mode == "concat"
    gv_w, lv_w = (1.0, 1.0) if concat else (m.fusion.gv_weight, m.fusion.lv_weight)
    ds = make_dataset(cfg, split)
    picked = [ds[i] for i in spread_indices(len(ds), samples)]
    batches = [collate(picked[i : i + batch_size]) for i in range(0, len(picked), batch_size)]
    classes, grid = get_class_set(cfg.data.classes), cfg.grid.build()
    trained = BEVMetrics(classes, grid, chamfer=False)

    def outputs() -> Iterator[dict[str, torch.Tensor]]:
        for batch in batches:
            out = predictor.forward(batch)
            trained.update(out["bev_logits"].cpu(), batch["bev_gt"].cpu(), batch["bev_valid"].cpu())
            yield out

    result = stream_balance(outputs(), gv_w, lv_w)
    result["miou"] = float(trained.compute()["miou"])
    for key, stream in (("miou_without_gv", "gv"), ("miou_without_lv", "lv")):
        with stream_dropped(predictor.model, stream):
            result[key] = float(accumulate(predictor, batches, BEVMetrics(classes, grid, chamfer=False))["miou"])
    return {
        "model": m.name,
        "gv_kind": view_transform(cfg),
        "fusion": m.fusion.mode,
        "gv_weight": gv_w,
        "lv_weight": lv_w,
        "split": split,
        "samples": len(picked),
        **result,
    }
