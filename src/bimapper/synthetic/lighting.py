"""Light and weather of a synthetic scene: sun, sky, exposure, and in the realistic world overcast,
rain, dusk and night with street lamps, headlights, wet roads, haze and sensor noise.

``Lighting.random`` is the flat world's clear day (unchanged: its caches and records stay valid);
``Lighting.weathered`` draws one of five conditions per scene (docs/synthetic.md). Shading of a
surface point with albedo ``a`` and unit normal ``n`` (world frame)::

    a * (ambient + diffuse * max(n . sun, 0) * lit + lamps * E_lamps * warm + headlights * E_head)

``lit`` is 0 in a cast shadow. ``E_lamps``: every street lamp as a point source, cosine over distance
squared, 1.0 straight under a lamp; ``E_head``: the ego's two headlights, a cos^12 cone along the
ego's forward axis tilted 3 deg down, about 1.0 on the road 8 m ahead (capped at 0.8; the lamps' sum at 1.2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

__all__ = ["Lighting", "CONDITIONS", "shade", "wet_sheen", "fog"]

CONDITIONS = ("clear", "overcast", "rain", "dusk", "night")
_CONDITION_P = (0.35, 0.2, 0.15, 0.15, 0.15)
# per condition: the fixed values, then the values drawn uniformly (name, low, high) in draw order
_PRESETS: dict[str, tuple[dict, tuple[tuple[str, float, float], ...]]] = {
    "clear": ({}, ()),
    "overcast": (
        {
            "ambient": 0.8,
            "diffuse": 0.08,
            "box_ambient": 0.75,
            "box_diffuse": 0.1,
            "sky_horizon": (178, 182, 188),
            "sky_zenith": (150, 155, 162),
            "tint": (0.97, 1.0, 1.04),
        },
        (("exposure", 0.85, 1.0),),
    ),
    "rain": (
        {
            "ambient": 0.68,
            "diffuse": 0.04,
            "box_ambient": 0.62,
            "box_diffuse": 0.05,
            "sky_horizon": (150, 154, 160),
            "sky_zenith": (118, 123, 130),
            "tint": (0.96, 1.0, 1.05),
            "noise_std": 3.5,
        },
        (("exposure", 0.72, 0.88), ("wet", 0.7, 1.0), ("fog_m", 90.0, 220.0)),
    ),
    "dusk": (
        {
            "ambient": 0.32,
            "diffuse": 0.5,
            "box_ambient": 0.28,
            "box_diffuse": 0.55,
            "tint": (1.15, 0.93, 0.72),
            "sky_horizon": (236, 160, 112),
            "sky_zenith": (72, 82, 132),
            "lamps": 0.45,
            "headlights": 0.6,
            "noise_std": 3.0,
        },
        (("exposure", 0.75, 0.9),),
    ),
    "night": (
        {
            "sun": (0.0, 0.0, 1.0),
            "ambient": 0.05,
            "diffuse": 0.0,
            "box_ambient": 0.05,
            "box_diffuse": 0.0,
            "tint": (1.0, 0.95, 0.88),
            "sky_horizon": (26, 29, 40),
            "sky_zenith": (8, 10, 18),
            "lamps": 1.0,
            "headlights": 1.0,
            "noise_std": 7.0,
        },
        (("exposure", 1.1, 1.4),),
    ),
}
_LAMP_RGB = np.array([1.0, 0.86, 0.62], np.float32)
_HEAD_RGB = np.array([1.0, 0.97, 0.9], np.float32)
# headlights in the ego frame (x forward, y left, z up: nuScenes' ego origin is the rear axle)
_HEADLIGHTS = np.array([[3.7, 0.75, 0.65], [3.7, -0.75, 0.65]])
_HEAD_AXIS = np.array([math.cos(math.radians(3)), 0.0, -math.sin(math.radians(3))])
_HEAD_GAIN = 0.5 * 8.0**2 / (0.65 / 8.0)  # each of the two gives 0.5 on flat road 8 m ahead


@dataclass(frozen=True)
class Lighting:
    sun: tuple[float, float, float] = (0.4, 0.3, 0.866)  # unit vector towards the sun (world)
    exposure: float = 1.0
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)
    sky_horizon: tuple[int, int, int] = (200, 215, 230)
    sky_zenith: tuple[int, int, int] = (90, 140, 210)
    condition: str = "clear"
    ambient: float = 0.55  # ground: ambient + diffuse * max(n . sun, 0)
    diffuse: float = 0.45
    box_ambient: float = 0.45  # objects: the flat world's 0.45 + 0.55 * lambert
    box_diffuse: float = 0.55
    wet: float = 0.0  # road wetness in [0, 1] (darker asphalt, sky reflections)
    fog_m: float = 0.0  # haze: contrast falls as exp(-distance / fog_m); 0 = none
    lamps: float = 0.0  # street-lamp strength (0 = off)
    headlights: float = 0.0
    noise_std: float | None = None  # sensor noise (grey levels) instead of the renderer's default

    @classmethod
    def random(cls, rng: np.random.Generator) -> Lighting:
        """The flat world's clear day: sun azimuth anywhere, elevation 25-70 deg, exposure and tint."""
        az, el = rng.uniform(0, 2 * math.pi), rng.uniform(math.radians(25), math.radians(70))
        sun = (math.cos(az) * math.cos(el), math.sin(az) * math.cos(el), math.sin(el))
        tint = tuple(float(v) for v in 1 + rng.normal(0, 0.04, 3))
        return cls(sun, float(rng.uniform(0.8, 1.15)), tint)  # type: ignore[arg-type]

    @classmethod
    def weathered(cls, rng: np.random.Generator, condition: str | None = None) -> Lighting:
        """One of :data:`CONDITIONS` (drawn 35 / 20 / 15 / 15 / 15 % unless given) with its sun, sky,
        light sources, wetness, haze and noise."""
        base = cls.random(rng)
        condition = condition or str(rng.choice(CONDITIONS, p=_CONDITION_P))
        if condition not in CONDITIONS:
            raise ValueError(f"lighting condition '{condition}': expected one of {', '.join(CONDITIONS)}")
        fixed, drawn = _PRESETS[condition]
        values = dict(fixed)
        if condition in ("dusk", "night"):  # both draw the low sun (night then ignores it): one stream
            az, el = rng.uniform(0, 2 * math.pi), math.radians(rng.uniform(4, 10))
            if condition == "dusk":
                values["sun"] = (math.cos(az) * math.cos(el), math.sin(az) * math.cos(el), math.sin(el))
        for name, low, high in drawn:  # in this order, from the scene's stream
            values[name] = float(rng.uniform(low, high))
        return replace(base, condition=condition, **values)

    @property
    def casts_shadows(self) -> bool:
        return self.diffuse > 0.2 and self.sun[2] > 0


def _lamp_irradiance(points: np.ndarray, normals: np.ndarray, lamps: np.ndarray) -> np.ndarray:
    out = np.zeros(len(points), np.float32)
    for lamp in lamps:
        v = lamp[None] - points
        d2 = np.einsum("mc,mc->m", v, v) + 1e-6
        cos = np.clip(np.einsum("mc,mc->m", v, normals) / np.sqrt(d2), 0, 1)
        out += (lamp[2] - points[:, 2]).clip(min=1.0) ** 2 * cos / d2
    return out


def _head_irradiance(points: np.ndarray, normals: np.ndarray, global_T_ego: np.ndarray) -> np.ndarray:
    rot, origin = global_T_ego[:3, :3], global_T_ego[:3, 3]
    axis = rot @ _HEAD_AXIS
    out = np.zeros(len(points), np.float32)
    for src in _HEADLIGHTS @ rot.T + origin:
        v = points - src[None]
        d = np.sqrt(np.einsum("mc,mc->m", v, v)) + 1e-6
        cone = np.clip(v @ axis / d, 0, 1) ** 12
        cos = np.clip(-np.einsum("mc,mc->m", v, normals) / d, 0, 1)
        out += _HEAD_GAIN * cone * cos / (d * d)
    return out


def shade(
    albedo: np.ndarray,
    points: np.ndarray,
    normals: np.ndarray,
    lit: np.ndarray,
    light: Lighting,
    lamps: np.ndarray | None,
    global_T_ego: np.ndarray,
    box: bool,
) -> np.ndarray:
    """Shaded colour ``(M, 3)`` of surface points ``(M, 3)`` (world) with unit normals, albedo ``(M, 3)``
    and ``lit (M,)`` (0 in shadow), by the formula of the module docstring."""
    ambient, diffuse = (light.box_ambient, light.box_diffuse) if box else (light.ambient, light.diffuse)
    sun = np.clip(normals @ np.asarray(light.sun, np.float64), 0, None) * lit
    gain = (ambient + diffuse * sun).astype(np.float32)[:, None] * np.ones(3, np.float32)
    if light.lamps > 0 and lamps is not None and len(lamps):
        near = lamps[np.hypot(*(lamps[:, :2] - global_T_ego[:2, 3]).T) < 70.0]
        if len(near):
            gain += light.lamps * np.minimum(_lamp_irradiance(points, normals, near), 1.2)[:, None] * _LAMP_RGB
    if light.headlights > 0:
        head = np.minimum(_head_irradiance(points, normals, global_T_ego), 0.8)
        gain += light.headlights * head[:, None] * _HEAD_RGB
    return albedo * gain


def wet_sheen(
    colour: np.ndarray, rays: np.ndarray, normals: np.ndarray, wet: np.ndarray, light: Lighting
) -> np.ndarray:
    """Wet asphalt: darker by up to 40 %, and mirroring the sky by Schlick's Fresnel term at the
    viewing angle (``rays (M, 3)`` world directions, ``wet (M,)`` in [0, 1])."""
    cos = np.abs(np.einsum("mc,mc->m", rays, normals)) / np.linalg.norm(rays, axis=1)
    fresnel = (0.02 + 0.98 * (1 - cos) ** 5).astype(np.float32)
    elev = np.clip(cos, 0, 1)[:, None]  # the mirrored ray leaves the road at the same elevation
    sky = (1 - elev) * np.asarray(light.sky_horizon, np.float32) + elev * np.asarray(light.sky_zenith, np.float32)
    k = (fresnel * wet)[:, None]
    return colour * (1 - 0.4 * wet[:, None]) * (1 - k) + sky * k


def fog(colour: np.ndarray, distance: np.ndarray, light: Lighting) -> np.ndarray:
    """Haze towards the horizon colour over ``distance (M,)`` metres (no-op without ``fog_m``)."""
    if light.fog_m <= 0:
        return colour
    keep = np.exp(-distance / light.fog_m).astype(np.float32)[:, None]
    return colour * keep + np.asarray(light.sky_horizon, np.float32) * (1 - keep)
