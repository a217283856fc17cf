"""Evaluation with the paper's protocol: metrics over a split, written as JSON and a Table-I-shaped
Markdown table."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from bimapper.config import Config
from bimapper.data.batch import collate
from bimapper.data.classes import get_class_set
from bimapper.engine.data import make_dataset
from bimapper.metrics import BEVMetrics

__all__ = ["evaluate", "metrics_markdown"]


def evaluate(
    model: torch.nn.Module | None,
    cfg: Config,
    split: str = "val",
    out_dir: str | Path | None = None,
    gt_as_pred: bool = False,
    limit: int | None = None,
    checkpoint: str = "",
    batch_size: int = 2,
    num_workers: int = 0,
) -> dict[str, Any]:
    """Metrics of ``model`` (or of the ground truth itself with ``gt_as_pred``) on ``split``.

    Writes ``out_dir/metrics.json`` and ``out_dir/metrics.md`` when ``out_dir`` is given.
    """
    classes = get_class_set(cfg.data.classes)
    grid = cfg.grid.build()
    ds = make_dataset(cfg, split)
    if limit:
        ds = Subset(ds, range(min(limit, len(ds))))
    loader = DataLoader(ds, batch_size=batch_size, collate_fn=collate, num_workers=num_workers)
    metrics = BEVMetrics(classes, grid)
    device = next(model.parameters()).device if model is not None else torch.device("cpu")
    if model is not None:
        model.eval()
    with torch.no_grad():
        for batch in tqdm(loader, desc=f"eval {split}", unit="batch"):
            if gt_as_pred:
                logits = batch["bev_gt"].float()
            else:
                batch = {k: v.to(device) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}
                logits = model(batch)["bev_logits"].float()
            metrics.update(logits.cpu(), batch["bev_gt"].cpu(), batch["bev_valid"].cpu())
    result = metrics.compute()
    res = grid.res[0]
    result.update(
        {
            "dataset": cfg.data.dataset,
            "split": split,
            "checkpoint": checkpoint,
            "gt_as_pred": gt_as_pred,
            "line_width_px": cfg.gt.line_width,
            "line_width_m": cfg.gt.line_width * res,
            "grid": grid.to_dict(),
        }
    )
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps(result, indent=2))
        (out / "metrics.md").write_text(metrics_markdown(result))
    return result


def metrics_markdown(m: dict[str, Any]) -> str:
    """The metrics as a table shaped like the paper's Table I (IoU, CD_p, CD_L, CD per class), or the
    Cam2BEV table (per-class IoU from one confusion matrix) for class sets without background."""
    names = m["classes"]
    grid = f"grid x {m['grid']['xbound']}, y {m['grid']['ybound']}; checkpoint: {m['checkpoint'] or '-'}" + (
        "; ground truth as prediction (protocol self-check)" if m.get("gt_as_pred") else ""
    )
    if "background" not in names:
        scored = [n for n in names if n != "occluded"]
        head = "| | " + " | ".join(f"{n} IoU" for n in scored) + " | mean IoU |"
        row = "| Bi-Mapper (this run) | " + " | ".join(f"{100 * m['iou'][names.index(n)]:.1f}" for n in scored)
        return "\n".join(
            [
                f"# Evaluation: {m['dataset']} {m['split']}",
                "",
                f"samples: {m['samples']}; {grid}",
                "",
                "IoU in % from one confusion matrix over the split (Cam2BEV protocol); occluded cells ignored.",
                "",
                head,
                "|---" * (len(scored) + 2) + "|",
                row + f" | {100 * m['miou']:.1f} |",
                "",
            ]
        )
    fg = [i for i, n in enumerate(names) if n != "background"]
    head = "| | " + " | ".join(f"{names[i]} IoU | CD_p | CD_L | CD" for i in fg) + " | all IoU |"
    sep = "|---" * (1 + 4 * len(fg) + 1) + "|"
    cells = []
    for i in fg:
        cells += (
            [f"{100 * m['iou'][i]:.1f}"] + [f"{m[k][i]:.3f}" for k in ("cd_pred", "cd_gt", "cd")]
            if "cd" in m
            else [f"{100 * m['iou'][i]:.1f}", "-", "-", "-"]
        )
    row = "| Bi-Mapper (this run) | " + " | ".join(cells) + f" | {100 * m['miou']:.1f} |"
    bands = [k for k in m if k.startswith("miou_")]
    lines = [
        f"# Evaluation: {m['dataset']} {m['split']}",
        "",
        f"samples: {m['samples']}; line width {m['line_width_px']} px = {m['line_width_m']:.2f} m; {grid}",
        "",
        "IoU in %, Chamfer distances in metres (HDMapNet protocol).",
        "",
        head,
        sep,
        row,
        "",
        "mIoU by distance band along x: " + ", ".join(f"{k[5:]}: {100 * m[k]:.1f}" for k in bands),
        "",
    ]
    return "\n".join(lines)
