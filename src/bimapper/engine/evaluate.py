"""Evaluation with the paper's protocol: metrics over a split, written as JSON and a Table-I-shaped
Markdown table."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from torch.utils.data import DataLoader, Subset

from bimapper.config import Config, with_overrides
from bimapper.config.typed import to_data
from bimapper.data.batch import collate
from bimapper.data.classes import ClassSet, get_class_set
from bimapper.engine.data import make_dataset
from bimapper.engine.datasets import gt_provider
from bimapper.engine.predict import Predictor
from bimapper.engine.run_folder import first_difference, get_dotted
from bimapper.errors import ConfigError
from bimapper.files import short
from bimapper.metrics import BEVMetrics
from bimapper.models.bimapper import MODELS, gv_kind
from bimapper.progress import progress

__all__ = ["MEMORY_MODES", "accumulate", "evaluate", "evaluate_checkpoint", "metrics_markdown"]

MEMORY_MODES = ("carry", "reset")
"""How evaluation treats a temporal model's state: carried through the split in order, or restarted at
every frame (the memory model's own single-frame score)."""


def evaluate(
    predictor: Predictor | None,
    cfg: Config,
    split: str = "val",
    out_dir: str | Path | None = None,
    gt_as_pred: bool = False,
    limit: int | None = None,
    checkpoint: str = "",
    batch_size: int = 2,
    num_workers: int = 0,
    memory: str = "carry",
) -> dict[str, Any]:
    """Metrics of ``predictor``'s model (or of the ground truth itself with ``gt_as_pred``) on ``split`` of
    ``cfg``'s dataset, by its class set's protocol. A temporal model streams the split in order with its
    state carried (``memory="carry"``), or restarts it at every frame (``"reset"``: what its memory
    adds at inference is the difference).

    Writes ``out_dir/metrics.json`` and ``out_dir/metrics.md`` when ``out_dir`` is given.
    """
    if predictor is None and not gt_as_pred:
        raise ConfigError("--checkpoint: required unless --gt-as-pred")
    if memory not in MEMORY_MODES:
        raise ConfigError(f"--memory: expected one of {MEMORY_MODES}, got {memory!r}")
    classes = get_class_set(cfg.data.classes)
    grid = cfg.grid.build()
    ds = make_dataset(cfg, split)
    if limit:
        ds = Subset(ds, range(min(limit, len(ds))))
    if cfg.model.temporal.enabled:  # in split order, one sample per step: the memory streams through
        batch_size = 1
    loader = DataLoader(ds, batch_size=batch_size, collate_fn=collate, num_workers=num_workers)
    batches = progress(loader, desc=f"eval {split}", unit="batch")
    vectors = None
    provider = gt_provider(cfg) if classes.protocol == "hdmapnet" else None
    if provider is not None:  # vector AP, vectoriser or heads (bimapper.vectors.evaluate)
        from bimapper.metrics.vector_ap import thresholds_for
        from bimapper.vectors.evaluate import VectorEvaluation

        vectors = VectorEvaluation(provider, classes, grid, thresholds_for(grid), head_cfg=cfg.model.vector)
    result = accumulate(None if gt_as_pred else predictor, batches, BEVMetrics(classes, grid), vectors, memory)
    res = grid.res[0]
    if predictor is not None and not gt_as_pred:
        result["device"] = str(predictor.device)
        result["precision"] = "bf16" if predictor.autocast_dtype is not None else "fp32"
    result.update(
        {
            "dataset": cfg.data.dataset,
            "model": cfg.model.name,
            "gv_kind": view_transform(cfg),
            "class_set": classes.name,
            "protocol": classes.protocol,
            "split": split,
            "checkpoint": checkpoint,
            "gt_as_pred": gt_as_pred,
            "line_width_px": cfg.gt.line_width,
            "line_width_m": cfg.gt.line_width * res,
            "grid": grid.to_dict(),
        }
    )
    if cfg.model.temporal.enabled:
        result["memory"] = memory
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps(result, indent=2))
        (out / "metrics.md").write_text(metrics_markdown(result, classes))
    return result


def accumulate(
    predictor: Predictor | None, batches: Iterable[dict], metrics: BEVMetrics, vectors=None, memory: str = "carry"
) -> dict[str, Any]:
    """``metrics`` over collated ``batches`` of ``predictor``'s logits (of the ground truth itself when
    ``predictor`` is None), computed; with ``vectors`` (a :class:`~bimapper.vectors.evaluate.VectorEvaluation`)
    also the vector AP, under ``"vector"``. A temporal model's state is carried from batch to batch
    (``memory="carry"``) or dropped after each (``"reset"``)."""
    state = None
    for batch in batches:
        if predictor is None:  # the ground truth as a confident prediction: logits +-10
            logits = batch["bev_gt"].float() * 20 - 10
        else:
            out = predictor.forward(batch, state)
            state = out.get("memory") if memory == "carry" else None  # a temporal model's state, to the next frame
            logits = out["bev_logits"].float()
        metrics.update(logits.cpu(), batch["bev_gt"].cpu(), batch["bev_valid"].cpu())
        if vectors is not None:
            vectors.update(batch, logits.cpu(), None if predictor is None else out)
    result = metrics.compute()
    if vectors is not None:
        result["vector"] = vectors.compute()
    return result


def evaluate_checkpoint(
    checkpoint: str | Path,
    overrides: list[str] | tuple[str, ...] = (),
    split: str = "val",
    out_dir: str | Path | None = None,
    limit: int | None = None,
    gt_as_pred: bool = False,
    device: str = "cpu",
    precision: str = "auto",
    memory: str = "carry",
) -> dict[str, Any]:
    """:func:`evaluate` of a checkpoint file on its own config (with dotted ``overrides``, e.g. another
    ``data.root``), on ``device`` (``cuda`` runs bf16 autocast unless ``precision="fp32"``), a temporal
    model's state carried or reset at every frame (``memory``)."""
    predictor = Predictor.from_checkpoint(checkpoint, device, precision)
    cfg = with_overrides(predictor.cfg, overrides)
    check_evaluation_overrides(predictor.cfg, cfg, checkpoint)
    return evaluate(predictor, cfg, split, out_dir, gt_as_pred, limit, str(checkpoint), memory=memory)


TRAINED_KEYS = ("model", "grid", "train", "data.classes", "data.image_size_hw")
"""What a checkpoint fixes: its architecture and weights (``model``), the BEV grid and class channels
they predict, the input size its view transforms were trained on, and how it was trained. An
evaluation override of any of these is refused; the others (the data, its split and rig, caches,
the ground-truth protocol) are applied."""


def check_evaluation_overrides(trained: Config, cfg: Config, checkpoint: str | Path) -> None:
    """Refuse ``cfg`` (the checkpoint's config ``trained`` with overrides) when it changes a
    :data:`TRAINED_KEYS` setting, naming the key and both values."""
    stored, now = to_data(trained), to_data(cfg)
    for key in TRAINED_KEYS:
        found = first_difference(get_dotted(stored, key), get_dotted(now, key), key)
        if found:
            name, old, new = found
            raise ConfigError(
                f"--set {name}: the checkpoint {checkpoint} was trained with {short(old)}; {short(new)} cannot apply "
                f"to a trained model (it fixes {', '.join(TRAINED_KEYS)}); only data, split, rig, cache and "
                "ground-truth settings can change at evaluation"
            )


MODEL_LABELS = {
    "bimapper": "Bi-Mapper",
    "gv_only": "GV-only",
    "lv_only": "LV-only",
    "ipm_cb": "IPM(CB)",
    "vpn": "VPN",
    "hdmapnet": "HDMapNet",
    "lss": "LSS",
    "bevformer": "BEVFormer (single frame)",
}
"""How a ``model.name`` is labelled in the tables."""

GV_LABELS = {"lss": "LSS", "hdmapnet": "HDMapNet", "ipm": "IPM(CB)", "vpn": "VPN", "bevformer": "BEVFormer"}
"""Bi-Mapper with a baseline in its GV slot (paper Table 9) is labelled by that baseline."""


def view_transform(cfg: Config) -> str | None:
    """The GV stream kind ``cfg``'s model runs (a baseline's own), None for a model without one."""
    spec = MODELS.get(cfg.model.name)
    return gv_kind(cfg, spec) if "gv" in spec.streams else None


def _row_label(m: dict[str, Any]) -> str:
    if m.get("gt_as_pred"):
        return "ground truth (self-check)"
    name = m.get("model", "")
    if name == "bimapper" and m.get("gv_kind", "mlp") in GV_LABELS:
        return f"{GV_LABELS[m['gv_kind']]} + LV stream (Bi-Mapper's, ASL + AML) (this run)"
    return f"{MODEL_LABELS.get(name, name or 'model')} (this run)"


def metrics_markdown(m: dict[str, Any], classes: ClassSet) -> str:
    """The metrics as a table shaped like the paper's Table I (IoU, CD_p, CD_L, CD per scored class) for
    the ``hdmapnet`` protocol, or the Cam2BEV table (per-class IoU from one confusion matrix)."""
    names = m["classes"]
    grid = (
        f"grid x {m['grid']['xbound']}, y {m['grid']['ybound']}; checkpoint: {m['checkpoint'] or '-'}"
        + ("; ground truth as prediction (protocol self-check)" if m.get("gt_as_pred") else "")
        + ("; memory restarted at every frame" if m.get("memory") == "reset" else "")
    )
    label = _row_label(m)
    if classes.protocol == "cam2bev":
        scored = classes.scored
        head = "| | " + " | ".join(f"{names[i]} IoU" for i in scored) + " | mean IoU |"
        row = f"| {label} | " + " | ".join(f"{100 * m['iou'][i]:.1f}" for i in scored)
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
    fg = classes.scored
    head = "| | " + " | ".join(f"{names[i]} IoU | CD_p | CD_L | CD" for i in fg) + " | all IoU |"
    sep = "|---" * (1 + 4 * len(fg) + 1) + "|"
    cells = []
    for i in fg:
        cells += (
            [f"{100 * m['iou'][i]:.1f}"] + [f"{m[k][i]:.3f}" for k in ("cd_pred", "cd_gt", "cd")]
            if "cd" in m
            else [f"{100 * m['iou'][i]:.1f}", "-", "-", "-"]
        )
    row = f"| {label} | " + " | ".join(cells) + f" | {100 * m['miou']:.1f} |"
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
    if "vector" in m:
        v = m["vector"]
        lines += _ap_table(
            v,
            label,
            f"Vector AP (%, MapTR's protocol: Chamfer thresholds {{ts}} m, polylines from the {v['source']}; "
            f"crossings as {v['crossings']}):",
        )
        if "hdmapnet" in v:
            lines += _ap_table(
                v["hdmapnet"],
                label,
                "HDMapNet's own AP (%, its evaluation code's definition: instance masks, clamped Chamfer "
                "thresholds {ts} m, per-sample AP at recalls 0.1-1.0; not comparable with the row above):",
            )
    return "\n".join(lines)


def _ap_table(v: dict, label: str, title: str) -> list[str]:
    """A one-row markdown table of per-class, per-threshold AP and the mAP, under ``title``."""
    ts = [f"{t:g}" for t in v["thresholds"]]
    return [
        title.format(ts=" / ".join(ts)),
        "",
        "| | " + " | ".join(f"{n} AP@{t}" for n in v["ap"] for t in ts) + " | mAP |",
        "|---" * (1 + len(v["ap"]) * len(ts) + 1) + "|",
        f"| {label} | " + " | ".join(_pct(v["ap"][n][t]) for n in v["ap"] for t in ts) + f" | {_pct(v['map'])} |",
        "",
    ]


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.1f}"  # None: no ground truth of that class
