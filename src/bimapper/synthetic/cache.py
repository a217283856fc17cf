"""Rendering a split of the synthetic world into its on-disk cache (resumable, optionally in parallel)."""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from bimapper import __version__
from bimapper.config import Config, save_config
from bimapper.files import read_json, write_text_atomic
from bimapper.parallel import spawn_context
from bimapper.progress import progress
from bimapper.rigs import load_rig
from bimapper.synthetic.cache_info import INFO_NAME, check_cache, render_settings
from bimapper.synthetic.dataset import (
    image_sizes,
    render_sample,
    sample_complete,
    sample_dir,
    synthetic_map,
    write_sample,
)
from bimapper.synthetic.town import town_map_id

__all__ = ["render_split", "write_dataset_info"]


def write_dataset_info(cfg: Config, out: Path, split: str) -> None:
    """Record what ``out`` holds (``dataset.json``: per split the settings that change a sample) and the
    config; a folder whose ``split`` holds samples of other settings is refused (see :func:`check_cache`)."""
    out.mkdir(parents=True, exist_ok=True)
    check_cache(cfg, split, out)
    info_path = out / INFO_NAME
    info = read_json(info_path, "render-cache record") if info_path.is_file() else {}
    info["bimapper"] = __version__
    info.setdefault("splits", {})[split] = render_settings(cfg, split)
    write_text_atomic(info_path, json.dumps(info, indent=1), "render-cache record")
    save_config(cfg, out)


def _render_one(job: tuple[Config, str, int, int, str]) -> None:
    cfg, split, scene, frame, out = job
    write_sample(out, render_sample(cfg, split, scene, frame))


def render_split(cfg: Config, split: str, out: str | Path, workers: int = 1) -> tuple[int, int]:
    """Render ``split`` of ``cfg``'s synthetic world into ``out`` (``dataset.json``, maps, samples);
    complete samples are skipped, incomplete ones rendered again. Returns (rendered, skipped)."""
    out = Path(out)
    load_rig(cfg.data.rig)  # a bad rig file (an escaping camera name, say) is refused before anything is written
    write_dataset_info(cfg, out, split)
    scenes, frames = cfg.data.synthetic.scenes[split], cfg.data.synthetic.frames
    (out / "maps").mkdir(parents=True, exist_ok=True)
    for t in range(min(cfg.data.synthetic.towns[split], scenes)):
        map_id = town_map_id(cfg.seed, split, t)
        source = synthetic_map(map_id)
        layers = {layer: [g.wkt for g in source.geometries(layer)] for layer in source.layers}
        write_text_atomic(out / "maps" / f"{map_id}.json", json.dumps(layers), "map file")
    todo = [
        (cfg, split, s, f, str(out))
        for s in range(scenes)
        for f in range(frames)
        # missing, cut short by a kill or a full disk, or anything the dataset would refuse to read
        if not sample_complete(sample_dir(out, split, s, f), image_sizes(cfg))
    ]
    skipped = scenes * frames - len(todo)
    with progress(total=len(todo), desc=f"synth {split}", unit="sample") as bar:
        if workers > 1:
            with ProcessPoolExecutor(workers, mp_context=spawn_context()) as pool:
                for _ in pool.map(_render_one, todo, chunksize=4):
                    bar.update()
        else:
            for job in todo:
                _render_one(job)
                bar.update()
    return len(todo), skipped
