"""Prediction panels: camera images in rig layout, IPM views, camera-plane predictions, BEV GT vs prediction."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from bimapper.data.classes import ClassSet  # noqa: E402
from bimapper.geometry import BEVGrid, CameraPlaneGrid  # noqa: E402
from bimapper.models.lv import ipm_images  # noqa: E402
from bimapper.viz.figures import save_figure  # noqa: E402
from bimapper.viz.gt import colour_index  # noqa: E402


def plot_prediction(
    batch: dict,
    out: dict,
    classes: ClassSet,
    grid: BEVGrid,
    ipm_plane: CameraPlaneGrid,
    path: str | Path,
    index: int = 0,
    vectors: tuple[list, list] | None = None,
) -> Path:
    """One sample of a batch and the model outputs for it; with ``vectors`` (ground-truth and predicted
    :class:`~bimapper.metrics.vector_ap.Polyline` lists, ego frame) the polylines are drawn over the
    two BEV panels, the predicted ones with an arrow at their last point (their direction).
    Returns ``path``."""
    images = batch["images"][index].permute(0, 2, 3, 1).cpu().numpy()
    n = images.shape[0]
    names = batch["meta"][index]["camera_names"]
    ipm = ipm_images({k: v[index : index + 1] for k, v in batch.items() if isinstance(v, torch.Tensor)}, ipm_plane)
    ipm = ipm[0].permute(0, 3, 2, 1).flip(1).cpu().numpy()  # (N, Zc, Xc, 3): z_c up, x_c right
    has_plane = "camplane_logits" in out
    rows = 4 if has_plane else 3
    fig, axes = plt.subplots(rows, n, figsize=(2.6 * n, 1.6 * rows + 3.6), dpi=100, squeeze=False)
    for i in range(n):
        axes[0, i].imshow(images[i])
        axes[0, i].set_title(names[i], fontsize=7)
        axes[1, i].imshow(np.clip(ipm[i], 0, 1), aspect="auto")
        axes[1, i].set_title("IPM (z_c up)", fontsize=7)
        if has_plane:
            pred = out["camplane_logits"][index, i].argmax(0).cpu().numpy()
            axes[2, i].imshow(colour_index(pred, classes).transpose(1, 0, 2)[::-1], aspect="auto")
            axes[2, i].set_title("plane prediction", fontsize=7)
    for ax in axes.ravel():
        ax.axis("off")
    for ax in axes[-1]:
        ax.remove()
    gs = axes[0, 0].get_gridspec()
    half = max(n // 2, 1)
    xmin, xmax, ymin, ymax = grid.extent
    invalid = ~batch["bev_valid"][index].cpu().numpy() if "bev_valid" in batch else None
    for k, (title, index_map, mask) in enumerate(
        (
            ("BEV ground truth (grey: not labelled)", batch["bev_gt"][index].argmax(0).cpu().numpy(), invalid),
            ("BEV prediction", out["bev_logits"][index].argmax(0).cpu().numpy(), None),
        )
    ):
        ax = fig.add_subplot(gs[rows - 1, k * half : (k + 1) * half if k == 0 else n])
        ax.imshow(colour_index(index_map, classes, mask)[::-1], extent=(xmin, xmax, ymin, ymax))
        if vectors is not None:
            _draw_polylines(ax, vectors[k], classes, arrows=k == 1)
            title += " + vectors" if k == 0 else " + vectoriser polylines"
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("ego x (m)", fontsize=7)
    fig.suptitle(batch["meta"][index]["sample_token"], fontsize=9)
    return save_figure(fig, path)


def _draw_polylines(ax, polylines: list, classes: ClassSet, arrows: bool) -> None:
    """Polylines in ego metres over a BEV axis (white outline under the class colour)."""
    for p in polylines:
        colour = np.asarray(classes.colours[p.cls]) / 255.0
        xs, ys = p.points[:, 0], p.points[:, 1]
        ax.plot(xs, ys, "-", color="white", lw=2.4, alpha=0.9)
        ax.plot(xs, ys, "-", color=colour, lw=1.2)
        if arrows and len(xs) >= 2:
            ax.annotate(
                "",
                xy=(xs[-1], ys[-1]),
                xytext=(xs[-2], ys[-2]),
                arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.2},
            )


def plot_curves(csv_path: str | Path, path: str | Path) -> Path:
    """Training loss and validation mIoU per epoch from Lightning's CSV log."""
    import csv

    rows = list(csv.DictReader(open(csv_path)))
    loss = [(int(r["epoch"]), float(r["train/loss_epoch"])) for r in rows if r.get("train/loss_epoch")]
    miou = [(int(r["epoch"]), float(r["val/miou"])) for r in rows if r.get("val/miou")]
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.2), dpi=100)
    if loss:
        ax[0].plot(*zip(*loss, strict=True), "o-")
    ax[0].set(title="training loss", xlabel="epoch")
    if miou:
        ax[1].plot(*zip(*miou, strict=True), "o-", color="C1")
    ax[1].set(title="validation mIoU (held-out towns)", xlabel="epoch", ylim=(0, 1))
    return save_figure(fig, path)


__all__ = ["plot_prediction", "plot_curves"]
