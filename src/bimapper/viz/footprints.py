"""Where each camera's LV plane lands in the ego BEV: a picture of the rig's IPM coverage."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from bimapper.geometry import BEVGrid, CameraPlaneGrid, camplane_cells_to_ego, ipm_sampling_grid  # noqa: E402
from bimapper.rigs import Rig  # noqa: E402
from bimapper.viz.figures import save_figure  # noqa: E402


def camplane_coverage(rig: Rig, plane: CameraPlaneGrid) -> tuple[torch.Tensor, torch.Tensor]:
    """Ego (x, y) ``(N, Xc, Zc, 2)`` of every plane cell, and ``(N, Xc, Zc)`` whether the camera sees it."""
    xy = camplane_cells_to_ego(plane, rig.ego_T_cam(torch.float64))
    _, seen = ipm_sampling_grid(plane, rig.intrinsics(torch.float64), rig.image_size_hw)
    return xy, seen


def plot_camplane_footprints(rig: Rig, bev: BEVGrid, plane: CameraPlaneGrid, path: str | Path) -> Path:
    """Draw the seen part of every camera's plane ``y_c = h`` in ego metres over the BEV grid.

    Ego forward is right and ego left is up (the project's plot convention). Returns ``path``.
    """
    xy, seen = camplane_coverage(rig, plane)
    fig, ax = plt.subplots(figsize=(10, 5.6), dpi=110)
    xmin, xmax, ymin, ymax = bev.extent
    ax.add_patch(plt.Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False, lw=1.5, ec="k", label="BEV grid"))
    colours = plt.get_cmap("tab10")(np.arange(len(rig)) % 10)
    for i, cam in enumerate(rig.cameras):
        pts = xy[i][seen[i]].numpy()
        ax.scatter(pts[:, 0], pts[:, 1], s=1, color=colours[i], alpha=0.35, rasterized=True)
        x, y = cam.ego_T_cam[:2, 3]
        dx, dy = cam.ego_T_cam[:2, 2]
        ax.annotate(
            "", xy=(x + 3 * dx, y + 3 * dy), xytext=(x, y), arrowprops={"arrowstyle": "->", "color": colours[i]}
        )
        ax.plot([], [], "s", color=colours[i], label=f"{cam.name} ({seen[i].float().mean():.0%} seen)")
    ax.add_patch(plt.Rectangle((-1.0, -0.95), 4.9, 1.9, color="0.3", alpha=0.6))
    ax.set(
        xlabel="ego x (m, forward)",
        ylabel="ego y (m, left)",
        aspect="equal",
        title=f"{rig.name}: camera planes y_c = {plane.height:g} m, x_c {plane.xbound}, z_c {plane.zbound}",
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, markerscale=2)
    return save_figure(fig, path)
