"""Picture of the realistic world's switches (docs/synthetic.md): one frame of one scene seen by the
front camera, the flat world beside each switch turned on alone, the five light conditions, and the
ego's pitch and roll over the scene with terrain and dynamics."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bimapper.config import Config, with_overrides  # noqa: E402
from bimapper.config.schema import RealismConfig  # noqa: E402
from bimapper.rigs import front_camera  # noqa: E402
from bimapper.synthetic.dataset import _realism, cached_world, render_sample, scene_of, town_of_scene  # noqa: E402
from bimapper.synthetic.lighting import CONDITIONS, Lighting  # noqa: E402
from bimapper.synthetic.render import RenderConfig, Renderer  # noqa: E402
from bimapper.synthetic.town import seed_for  # noqa: E402
from bimapper.viz.figures import save_figure  # noqa: E402

__all__ = ["plot_realism"]


def _only(cfg: Config, switches: tuple[str, ...]) -> Config:
    return with_overrides(
        cfg, [f"data.synthetic.realism.{k}={str(k in switches).lower()}" for k in RealismConfig.SWITCHES]
    )


def _front(cfg: Config, split: str, scene: int, frame: int) -> np.ndarray:
    sample = render_sample(cfg, split, scene, frame)
    return sample["images"][front_camera(sample["meta"]["camera_names"])].transpose(1, 2, 0)


def _euler(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pitch = -np.degrees(np.arcsin(np.clip(poses[:, 2, 0], -1, 1)))
    roll = np.degrees(np.arctan2(poses[:, 2, 1], poses[:, 2, 2]))
    return pitch, roll


def plot_realism(cfg: Config, split: str, scene: int, frame: int, path: str | Path) -> Path:
    """Draw the figure of the module docstring for ``cfg`` (its realism settings give the strengths;
    each row turns one switch on alone). Returns ``path``."""
    flat = _front(_only(cfg, ()), split, scene, frame)
    rows = [("terrain", ("terrain",)), ("shadows", ("shadows",)), ("surface", ("surface",)), ("traffic", ("traffic",))]
    fig = plt.figure(figsize=(15, 2.6 * (len(rows) + 2)), dpi=100)
    grid = fig.add_gridspec(len(rows) + 2, 5)
    for r, (name, switches) in enumerate(rows):
        for c, (img, title) in enumerate(
            ((flat, "flat world"), (_front(_only(cfg, switches), split, scene, frame), f"+ {name}"))
        ):
            ax = fig.add_subplot(grid[r, 2 * c : 2 * c + 2])
            ax.imshow(img)
            ax.set_title(title, fontsize=9)
            ax.axis("off")
    # the five light conditions on the full realistic world, the same frame
    full = _only(cfg, RealismConfig.SWITCHES)
    sc = scene_of(full, split, scene)
    world = cached_world(full.seed, split, sc.town_index, _realism(full))
    renderer = Renderer(town_of_scene(full, split, scene), RenderConfig(), world)
    rig = sc.rig.resized(full.data.image_size_hw)
    front = [front_camera(list(rig.camera_names))]
    for c, condition in enumerate(CONDITIONS):
        light = Lighting.weathered(np.random.default_rng(seed_for("light", full.seed, split, scene)), condition)
        out = renderer.render(sc.poses[frame], rig, float(sc.times[frame]), light, noise_seed=frame)
        ax = fig.add_subplot(grid[len(rows), c])
        ax.imshow(out["images"][front[0]])
        ax.set_title(f"all switches, {condition}", fontsize=9)
        ax.axis("off")
    ax = fig.add_subplot(grid[len(rows) + 1, :])
    for switches, style, label in (
        ((), ":", "flat world (body noise only)"),
        (("terrain", "dynamics"), "-", "terrain + dynamics"),
    ):
        pitch, roll = _euler(scene_of(_only(cfg, switches), split, scene).poses)
        t = np.arange(len(pitch)) * 0.5
        ax.plot(t, pitch, style, color="#c03030", label=f"pitch, {label}")
        ax.plot(t, roll, style, color="#3050c0", label=f"roll, {label}")
    ax.set_xlabel("time in the scene (s)")
    ax.set_ylabel("degrees (pitch > 0: nose down)")
    ax.legend(fontsize=8, ncol=2)
    ax.grid(alpha=0.3)
    fig.suptitle(
        f"synthetic world, {split} scene {scene} frame {frame}: each realism switch alone, then all", fontsize=11
    )
    fig.tight_layout()
    return save_figure(fig, path)
