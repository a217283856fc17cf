"""Picture of a synthetic-world sample: the cameras in rig layout and a top-down view of the town."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from shapely.plotting import plot_polygon  # noqa: E402

from bimapper.geometry import FlatPose  # noqa: E402
from bimapper.synthetic.town import Town  # noqa: E402
from bimapper.viz.figures import save_figure  # noqa: E402

_KIND_COLOUR = {
    "building": "#b07a5a",
    "vehicle": "#d03030",
    "truck": "#9050c0",
    "pole": "#303030",
    "tree_trunk": "#6a4a2a",
    "tree_crown": "#3c7a30",
}


def plot_synthetic_sample(sample: dict, town: Town, path: str | Path, half: float = 40.0) -> Path:
    """Draw ``sample``'s camera images (rig order, rows of 3) and the town around the ego with the
    camera frusta (ego forward is right, ego left is up). Returns ``path``."""
    images = np.asarray(sample["images"]).transpose(0, 2, 3, 1)
    n = len(images)
    cols = 3 if n > 4 else 2
    rows = math.ceil(n / cols)
    fig = plt.figure(figsize=(4.2 * cols + 6.5, 2.0 * rows * 1.25 + 0.6), dpi=110)
    grid = fig.add_gridspec(rows, cols + 2)
    names = sample["meta"]["camera_names"]
    for i in range(n):
        ax = fig.add_subplot(grid[i // cols, i % cols])
        ax.imshow(images[i])
        ax.set_title(names[i], fontsize=8)
        ax.axis("off")
    ax = fig.add_subplot(grid[:, cols:])
    flat = FlatPose.of(np.asarray(sample["ego_pose"], np.float64))
    to_ego, ex, ey = flat.to_ego, flat.tx, flat.ty

    from shapely import transform

    def ego_geom(g):
        return transform(g, to_ego)

    for g in [town.walkway_area] if town.walkway_area is not None else []:
        plot_polygon(ego_geom(g), ax=ax, color="#c8c6c0", add_points=False, linewidth=0)
    plot_polygon(ego_geom(town.road_area), ax=ax, color="#505055", add_points=False, linewidth=0.5)
    for g in town.paint.white:
        plot_polygon(ego_geom(g), ax=ax, color="white", add_points=False, linewidth=0)
    for g in town.paint.yellow:
        plot_polygon(ego_geom(g), ax=ax, color="#e0b828", add_points=False, linewidth=0)
    t = float(sample["meta"].get("frame", 0)) * 0.5
    for b in town.boxes_at(t):
        if math.hypot(b.x - ex, b.y - ey) < half * 1.6:
            plot_polygon(ego_geom(b.footprint()), ax=ax, color=_KIND_COLOUR[b.kind], add_points=False, alpha=0.85)
    ax.add_patch(plt.Rectangle((-1.0, -0.95), 4.9, 1.9, color="#2060ff", zorder=5))
    k = np.asarray(sample["intrinsics"], np.float64)
    e = np.asarray(sample["ego_T_cam"], np.float64)
    h, w = images.shape[1:3]
    colours = plt.get_cmap("tab10")(np.arange(n) % 10)
    for i in range(n):
        rays = np.linalg.inv(k[i]) @ np.array([[-0.5, w - 0.5], [h / 2, h / 2], [1, 1]])
        rays = e[i, :3, :3] @ (rays / np.linalg.norm(rays[[0, 2]], axis=0) * 18)
        o = e[i, :3, 3]
        for r in rays.T:
            ax.plot([o[0], o[0] + r[0]], [o[1], o[1] + r[1]], color=colours[i], lw=1.2, zorder=6)
        ax.text(
            o[0] + rays[0].mean() * 1.05,
            o[1] + rays[1].mean() * 1.05,
            names[i],
            fontsize=6,
            color=colours[i],
            zorder=7,
            ha="center",
        )
    ax.set(
        xlim=(-half, half),
        ylim=(-half, half),
        aspect="equal",
        xlabel="ego x (m)",
        ylabel="ego y (m)",
        title=f"{sample['meta']['map_id']}  {sample['meta']['sample_token']}",
    )
    ax.set_facecolor("#607048")
    return save_figure(fig, path)
