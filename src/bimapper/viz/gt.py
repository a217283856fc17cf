"""Picture of a sample's ground truth: camera images with the map vectors projected at ground
height, the BEV ground truth, and every camera's plane ground truth, in the class colours."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from bimapper.data.classes import ClassSet  # noqa: E402
from bimapper.geometry import BEVGrid, CameraPlaneGrid, FlatPose, apply_transform, invert_transform, project  # noqa: E402
from bimapper.gt.vectors import MapVector  # noqa: E402
from bimapper.viz.figures import save_figure  # noqa: E402


def colour_index(index: np.ndarray, classes: ClassSet, invalid: np.ndarray | None = None) -> np.ndarray:
    """Class-index map -> RGB uint8 in the registry colours (invalid cells light grey)."""
    rgb = np.array(classes.colours, np.uint8)[index]
    if invalid is not None:
        rgb[invalid] = (215, 215, 215)
    return rgb


def _vectors_in_camera(vectors: list[MapVector], pose: np.ndarray, ego_T_cam: np.ndarray, k: np.ndarray):
    """Each vector's points (yaw-only ego frame, z = 0) as pixels of one camera, split where invalid."""
    flat = FlatPose.of(pose)
    cam_T_global = invert_transform(torch.from_numpy(pose @ ego_T_cam))
    for v in vectors:
        dense = np.concatenate(
            [np.linspace(a, b, 5, endpoint=False) for a, b in zip(v.points[:-1], v.points[1:], strict=True)]
            + [v.points[-1:]]
        )
        g = np.stack([*flat.to_global(dense[:, 0], dense[:, 1]), np.zeros(len(dense))], -1)
        pix, valid = project(apply_transform(cam_T_global, torch.from_numpy(g)), torch.from_numpy(k))
        yield v.cls, pix.numpy(), valid.numpy()


def plot_gt(
    sample: dict, vectors: list[MapVector], classes: ClassSet, grid: BEVGrid, plane: CameraPlaneGrid, path: str | Path
) -> Path:
    images = np.asarray(sample["images"]).transpose(0, 2, 3, 1)
    n, h, w = images.shape[:3]
    names = sample["meta"]["camera_names"]
    cols = 3 if n > 4 else 2
    cam_rows = math.ceil(n / cols)
    fig = plt.figure(figsize=(4.0 * cols + 7.0, 1.6 * cam_rows * 2 + 1.0), dpi=100)
    gs = fig.add_gridspec(cam_rows * 2, cols + 2)
    pose = np.asarray(sample["ego_pose"], np.float64)
    e = np.asarray(sample["ego_T_cam"], np.float64)
    k = np.asarray(sample["intrinsics"], np.float64)
    colours = np.array(classes.colours) / 255.0
    plane_gt = np.asarray(sample["camplane_gt"]).argmax(axis=1)
    plane_valid = np.asarray(sample["camplane_valid"])
    for i in range(n):
        ax = fig.add_subplot(gs[2 * (i // cols), i % cols])
        ax.imshow(images[i])
        for cls, pix, valid in _vectors_in_camera(vectors, pose, e[i], k[i]):
            pts = np.where(valid[:, None], pix, np.nan)
            ax.plot(pts[:, 0], pts[:, 1], color=colours[cls], lw=1.2)
        ax.set(xlim=(-0.5, w - 0.5), ylim=(h - 0.5, -0.5), title=names[i])
        ax.axis("off")
        ax = fig.add_subplot(gs[2 * (i // cols) + 1, i % cols])
        # plane maps: rows x_c, columns z_c; drawn with z_c (forward) up and x_c (right) to the right
        ax.imshow(colour_index(plane_gt[i], classes, ~plane_valid[i]).transpose(1, 0, 2)[::-1], aspect="auto")
        ax.set_title(f"{names[i]} plane (x_c right, z_c up)", fontsize=7)
        ax.axis("off")
    ax = fig.add_subplot(gs[:, cols:])
    bev = np.asarray(sample["bev_gt"]).argmax(axis=0)
    invalid = ~np.asarray(sample["bev_valid"]) if "bev_valid" in sample else None
    xmin, xmax, ymin, ymax = grid.extent
    ax.imshow(colour_index(bev, classes, invalid)[::-1], extent=(xmin, xmax, ymin, ymax))  # rows flipped: ego left up
    ax.add_patch(plt.Rectangle((-1.0, -0.95), 4.9, 1.9, color="#2060ff"))
    ax.set(xlabel="ego x (m)", ylabel="ego y (m)", title=f"BEV ground truth  {sample['meta']['sample_token']}")
    for c in range(classes.num_classes):
        if c == classes.background:
            continue
        ax.plot([], [], "s", color=colours[c], label=classes.names[c])
    ax.legend(loc="upper right", fontsize=7)
    return save_figure(fig, path)
