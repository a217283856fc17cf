"""The pictures behind ``bimapper viz``: a synthetic sample, a sample's ground truth, a checkpoint's
prediction, and a rig's camera planes. Each writes one PNG and returns its path."""

from __future__ import annotations

from pathlib import Path

from bimapper.config import Config, with_overrides
from bimapper.data.batch import collate
from bimapper.data.classes import get_class_set
from bimapper.engine.data import make_dataset
from bimapper.engine.datasets import gt_provider, open_dataset
from bimapper.engine.predict import Predictor
from bimapper.errors import ConfigError
from bimapper.rigs import front_camera, load_rig

__all__ = [
    "draw_camera_planes",
    "draw_drive",
    "draw_gt",
    "draw_prediction",
    "draw_realism",
    "draw_synthetic",
    "sample_polylines",
]


def draw_camera_planes(cfg: Config, out: str | Path) -> Path:
    """The rig's camera planes (IPM footprints) on the BEV grid."""
    from bimapper.viz.footprints import plot_camplane_footprints

    rig = load_rig(cfg.data.rig).resized(cfg.data.image_size_hw)
    return plot_camplane_footprints(rig, cfg.grid.build(), cfg.camplane.ipm_grid().with_shape((64, 176)), out)


def draw_gt(cfg: Config, split: str, index: int, out: str | Path) -> Path:
    """Sample ``index`` of ``split`` with its ground truth (map vectors in the cameras where the ground
    truth is drawn from a map, the BEV raster, the camera planes)."""
    from bimapper.viz.gt import plot_gt

    ds, provider = open_dataset(cfg, split), gt_provider(cfg)
    sample, vectors = ds[index], []
    if provider is not None:
        sample, vectors = provider.attach(sample), provider.vectors(sample)
    classes = get_class_set(cfg.data.classes)
    return plot_gt(sample, vectors, classes, cfg.grid.build(), cfg.camplane.asl_grid(), out)


def draw_synthetic(cfg: Config, split: str, index: int, out: str | Path) -> Path:
    """A synthetic-world sample: the cameras and a top-down view of its town."""
    from bimapper.synthetic.dataset import SyntheticDataset, town_of_scene
    from bimapper.viz.synthetic import plot_synthetic_sample

    if cfg.data.dataset != "synthetic":
        raise ConfigError(f"data.dataset: 'viz synthetic' draws the synthetic world, not '{cfg.data.dataset}'")
    ds = SyntheticDataset(cfg, split)
    scene, _ = ds.index(index)
    return plot_synthetic_sample(ds[index], town_of_scene(cfg, split, scene), out)


def draw_realism(cfg: Config, split: str, index: int, out: str | Path) -> Path:
    """The realistic world's switches, each alone beside the flat world, on sample ``index``'s frame."""
    from bimapper.synthetic.dataset import SyntheticDataset
    from bimapper.viz.realism import plot_realism

    if cfg.data.dataset != "synthetic":
        raise ConfigError(f"data.dataset: 'viz realism' draws the synthetic world, not '{cfg.data.dataset}'")
    scene, frame = SyntheticDataset(cfg, split).index(index)
    return plot_realism(cfg, split, scene, frame, out)


def draw_prediction(checkpoint: str | Path, overrides: list[str], split: str, index: int, out: str | Path) -> Path:
    """A checkpoint's prediction panel for sample ``index`` of ``split`` (the checkpoint's config, with
    ``overrides``)."""
    from bimapper.viz.panels import plot_prediction

    predictor = Predictor.from_checkpoint(checkpoint)
    cfg = with_overrides(predictor.cfg, overrides)
    batch = collate([make_dataset(cfg, split)[index]])
    outputs = predictor.forward(batch)
    return plot_prediction(
        batch,
        outputs,
        predictor.classes,
        predictor.grid,
        cfg.camplane.ipm_grid(),
        out,
        vectors=sample_polylines(cfg, batch, outputs),
    )


def draw_drive(
    checkpoint: str | Path, overrides: list[str], split: str, scene: int, out: str | Path, frames: int | None = None
) -> Path:
    """A clip of ``scene`` of ``split`` (synthetic world): camera, ground truth and prediction per
    frame, a temporal model's memory carried (bimapper.viz.drive)."""
    from bimapper.viz.drive import drive_frame, write_clip

    predictor = Predictor.from_checkpoint(checkpoint)
    cfg = with_overrides(predictor.cfg, overrides)
    if cfg.data.dataset != "synthetic":
        raise ConfigError(f"data.dataset: 'viz drive' walks a synthetic-world scene, not '{cfg.data.dataset}'")
    n = cfg.data.synthetic.frames
    if not 0 <= scene < cfg.data.synthetic.scenes[split]:
        raise ConfigError(f"--scene {scene}: {split} has scenes 0..{cfg.data.synthetic.scenes[split] - 1}")
    ds = make_dataset(cfg, split)
    memory, clip = None, []
    for f in range(min(frames or n, n)):
        batch = collate([ds[scene * n + f]])
        result = predictor.forward(batch, memory)
        memory = result.get("memory")
        camera = batch["images"][0, front_camera(batch["meta"][0]["camera_names"])].permute(1, 2, 0).cpu().numpy()
        label = f"{split} scene {scene} frame {f}: camera | ground truth | prediction" + (
            " (memory carried)" if memory is not None else ""
        )
        clip.append(
            drive_frame(
                camera,
                batch["bev_gt"][0].argmax(0).cpu().numpy(),
                result["bev_logits"][0].argmax(0).cpu().numpy(),
                predictor.classes,
                label,
            )
        )
    return write_clip(clip, out)


def sample_polylines(cfg: Config, batch: dict, outputs: dict, index: int = 0) -> tuple[list, list] | None:
    """(ground-truth, predicted) polylines of sample ``index`` of a batch, ego frame; None where the
    dataset has no map vectors or the class set is not the HDMapNet protocol."""
    from bimapper.vectors import HEAD_KEYS, predicted_polylines
    from bimapper.vectors.evaluate import ground_truth_polylines

    provider, classes, grid = gt_provider(cfg), get_class_set(cfg.data.classes), cfg.grid.build()
    if provider is None or classes.protocol != "hdmapnet":
        return None
    sample = {"ego_pose": batch["ego_pose"][index].cpu(), "meta": batch["meta"][index]}
    probs = outputs["bev_logits"][index].float().sigmoid().cpu().numpy()
    heads = {k: outputs[k][index].float().cpu().numpy() for k in HEAD_KEYS if k in outputs} or None
    pred = predicted_polylines(probs, grid, classes, heads, cfg.model.vector)
    return ground_truth_polylines(provider, sample, grid), pred
