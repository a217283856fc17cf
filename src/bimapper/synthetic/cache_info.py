"""What a render cache holds (``dataset.json``): per split, the settings that change a sample, checked
whenever the cache is written or read so that samples of another rig, seed or size are never used."""

from __future__ import annotations

import json
from pathlib import Path

from bimapper.config import Config
from bimapper.errors import ConfigError
from bimapper.files import read_json
from bimapper.rigs import load_rig

__all__ = ["INFO_NAME", "RENDER_VERSION", "check_cache", "render_settings"]

INFO_NAME = "dataset.json"
# The renderer's version: bump it with any change that alters a rendered pixel, pose or calibration
# (a speed-up that keeps them bit-for-bit, as 2026-12-21's, leaves it). From 2 on it is recorded in
# the cache settings, so caches (and the experiments' per-settings cache folders) of an older
# renderer are refused or not reused; version 1, every render to date, is recorded as its absence.
RENDER_VERSION = 1
_INFO_ADVICE = (
    " (it records how the cache was rendered; delete the cache folder, or render into a new one with `bimapper synth`)"
)


def render_settings(cfg: Config, split: str) -> dict:
    """Everything that changes a rendered sample of ``split`` (the scene count only adds scenes)."""
    sc = cfg.data.synthetic
    settings = {
        "seed": cfg.seed,
        "rig": load_rig(cfg.data.rig).to_dict(),
        "image_size_hw": list(cfg.data.image_size_hw),
        "towns": sc.towns[split],
        "frames": sc.frames,
        "calibration_jitter": sc.calibration_jitter,
        "body_motion": sc.body_motion,
        "supersample": sc.supersample,
        "ipm_size_hw": list(sc.ipm_size_hw) if sc.ipm_size_hw else None,
    }
    if RENDER_VERSION > 1:
        settings["renderer"] = RENDER_VERSION
    rr = sc.rig_randomization
    if rr.enabled and split in rr.splits:  # absent when off, so caches written before it stay valid
        settings["rig_randomization"] = [list(r) for r in rr.ranges()]
    if sc.realism.any():  # likewise absent in today's (flat) world
        settings["realism"] = sc.realism.settings()
    return settings


def _differences(recorded: dict, wanted: dict) -> list[str]:
    keys = sorted(set(recorded) | set(wanted))
    return [
        f"{k}: cache {_short(recorded.get(k))}, config {_short(wanted.get(k))}"
        for k in keys
        if recorded.get(k) != wanted.get(k)
    ]


def _short(value) -> str:
    if isinstance(value, dict) and "name" in value:  # a rig: its name, enough to tell them apart in a message
        return f"rig '{value['name']}' ({len(value.get('cameras', []))} cameras)"
    return json.dumps(value)


def check_cache(cfg: Config, split: str, cache: Path) -> None:
    """Refuse a render cache whose ``split`` was rendered with other settings than ``cfg``'s (the message
    lists what differs), or whose samples carry no record of how they were rendered."""
    info_path = cache / INFO_NAME
    has_samples = (cache / split).is_dir() and any((cache / split).iterdir())
    if not info_path.is_file():
        if has_samples:
            raise ConfigError(
                f"data.synthetic.cache: {cache} holds {split} samples but no {INFO_NAME} saying how they were "
                "rendered; render into a new folder with `bimapper synth`"
            )
        return
    recorded = read_json(info_path, "render-cache record", _INFO_ADVICE).get("splits", {}).get(split)
    if recorded is None:
        if has_samples:
            raise ConfigError(
                f"data.synthetic.cache: {cache}/{INFO_NAME} has no render settings for '{split}' (written by an "
                "older bimapper); render into a new folder with `bimapper synth`"
            )
        return
    diff = _differences(recorded, render_settings(cfg, split))
    if diff:
        raise ConfigError(
            f"data.synthetic.cache: {cache} holds '{split}' samples rendered with other settings ("
            + "; ".join(diff)
            + "); use another cache folder or the settings it was rendered with"
        )
