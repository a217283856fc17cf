"""Scenes: an ego trajectory through a town, like a nuScenes scene (~40 frames at 2 Hz).

The ego drives along lane centres (right-hand traffic), turns at intersections, keeps a plausible
speed and has small per-frame body pitch and roll; each scene also draws a per-scene calibration
jitter of the rig. Everything is a pure function of (seed, split, scene) and the configs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from shapely.geometry import LineString

from bimapper.geometry import make_transform, rotation_from_euler
from bimapper.rigs import Camera, Rig
from bimapper.rigs.variants import RigVariant, apply_variant
from bimapper.synthetic.terrain import Terrain, terrain_pose
from bimapper.synthetic.town import Road, Town, seed_for

__all__ = ["SceneConfig", "Scene", "make_scene", "jitter_rig", "randomize_rig"]


@dataclass(frozen=True)
class SceneConfig:
    frames: int = 40
    frame_dt: float = 0.5  # seconds (2 Hz keyframes)
    speed_mps: tuple[float, float] = (5.0, 11.0)
    body_pitch_deg: float = 0.6  # std of per-frame body pitch / roll (recorded in the ego pose only)
    body_roll_deg: float = 0.4
    jitter_height_m: float = 0.03  # std of per-scene calibration jitter (reported in the calibration)
    jitter_pitch_deg: float = 0.5
    jitter_roll_deg: float = 0.3
    jitter_yaw_deg: float = 0.5
    jitter_focal: float = 0.01  # relative
    # per-scene rig randomisation: ((name, low, high), ...) of RigVariant fields, drawn uniformly; () = off
    rig_ranges: tuple[tuple[str, float, float], ...] = ()


@dataclass(frozen=True)
class Scene:
    """A town id, the ego path and per-frame poses; ``rig`` is the jittered calibration of the scene."""

    town_index: int
    poses: np.ndarray  # (F, 4, 4) global_T_ego with body pitch / roll
    times: np.ndarray  # (F,) seconds
    rig: Rig


def _route(town: Town, rng: np.random.Generator, length: float) -> LineString:
    """Concatenate lane centres from road to road until the path is ``length`` metres long."""
    road = town.roads[int(rng.integers(len(town.roads)))]
    forward = bool(rng.integers(2))
    lane = int(rng.integers(road.lanes))
    coords: list[tuple[float, float]] = []
    total = 0.0
    while total < length:
        line = road.lane_centre(min(lane, road.lanes - 1), forward)
        coords += list(line.coords)
        total = LineString(coords).length if len(coords) > 1 else 0.0
        node = road.b if forward else road.a
        options: list[Road] = [r for r in town.roads if node in (r.a, r.b) and r is not road]
        if not options:
            options = [road]
        road = options[int(rng.integers(len(options)))]
        forward = road.a == node
        lane = int(rng.integers(road.lanes))
    return LineString(coords)


@dataclass(frozen=True)
class Dynamics:
    """A speed that varies as ``v0 + A sin(w t + phi)`` and the body's response: pitch ``pitch_per_accel``
    rad per m/s^2 of deceleration (nose down when braking), roll ``roll_per_accel`` rad per m/s^2 of
    lateral acceleration (outward in a turn), each clipped to ``max_angle``."""

    amplitude: float
    omega: float
    phase: float
    pitch_per_accel: float
    roll_per_accel: float
    max_angle: float

    @classmethod
    def draw(cls, rng: np.random.Generator, speed: float, max_pitch_deg: float) -> Dynamics:
        omega = 2 * math.pi / rng.uniform(8.0, 16.0)
        accel = rng.uniform(1.0, 3.0)  # peak m/s^2 (firm braking is about 3-4)
        amplitude = min(accel / omega, 0.7 * speed)
        per_accel = math.radians(max_pitch_deg) / 3.0  # the limit reached at 3 m/s^2
        return cls(
            amplitude, omega, rng.uniform(0, 2 * math.pi), per_accel, 0.8 * per_accel, math.radians(max_pitch_deg)
        )

    def distance(self, t: float, v0: float) -> float:
        return v0 * t + self.amplitude / self.omega * (math.cos(self.phase) - math.cos(self.omega * t + self.phase))

    def speed(self, t: float, v0: float) -> float:
        return v0 + self.amplitude * math.sin(self.omega * t + self.phase)

    def accel(self, t: float) -> float:
        return self.amplitude * self.omega * math.cos(self.omega * t + self.phase)


def _heading(path: LineString, s: float) -> float:
    p, q = path.interpolate(s), path.interpolate(s + 1.0)
    return math.atan2(q.y - p.y, q.x - p.x)


def make_scene(
    town: Town,
    town_index: int,
    rig: Rig,
    seed: int,
    split: str,
    scene: int,
    cfg: SceneConfig = SceneConfig(),
    terrain: Terrain | None = None,
    dynamics_pitch_deg: float | None = None,
) -> Scene:
    """Scene ``scene`` of ``split``. With ``terrain`` the ego rests on it (height, pitch and roll in the
    pose); with ``dynamics_pitch_deg`` its speed varies and the body pitches and rolls with the
    accelerations (up to that angle). Both draw from their own streams: the route stays the same."""
    rng = np.random.default_rng(seed_for("scene", seed, split, scene))
    speed = rng.uniform(*cfg.speed_mps)
    duration = (cfg.frames - 1) * cfg.frame_dt
    dyn = None
    if dynamics_pitch_deg is not None:
        dyn = Dynamics.draw(np.random.default_rng(seed_for("dynamics", seed, split, scene)), speed, dynamics_pitch_deg)
    path = _route(town, rng, speed * duration + 20.0 if dyn is None else (speed + dyn.amplitude) * duration + 22.0)
    start = rng.uniform(0, 10.0)
    times = np.arange(cfg.frames) * cfg.frame_dt
    poses = []
    for t in times:
        s = start + (dyn.distance(t, speed) if dyn else speed * t)
        p = path.interpolate(s)
        yaw = _heading(path, s)
        pitch, roll = np.radians(rng.normal(0, cfg.body_pitch_deg)), np.radians(rng.normal(0, cfg.body_roll_deg))
        z = 0.0
        if terrain is not None:
            z, yaw, t_pitch, t_roll = terrain_pose(terrain, p.x, p.y, yaw)
            pitch, roll = pitch + t_pitch, roll + t_roll
        if dyn is not None:
            yaw_rate = (_heading(path, s + 0.5) - _heading(path, s - 0.5) + math.pi) % (2 * math.pi) - math.pi
            lateral = dyn.speed(t, speed) ** 2 * yaw_rate  # v^2 * curvature (per metre of path: yaw change / 1 m)
            pitch += float(np.clip(-dyn.pitch_per_accel * dyn.accel(t), -dyn.max_angle, dyn.max_angle))
            roll += float(np.clip(dyn.roll_per_accel * lateral, -dyn.max_angle, dyn.max_angle))
        rot = rotation_from_euler(
            torch.tensor(yaw, dtype=torch.float64),
            torch.tensor(pitch, dtype=torch.float64),
            torch.tensor(roll, dtype=torch.float64),
        )
        poses.append(make_transform(rot, torch.tensor([p.x, p.y, z], dtype=torch.float64)).numpy())
    if cfg.rig_ranges:  # own stream: the route, poses and jitter draws stay those of the base rig
        rig = randomize_rig(rig, np.random.default_rng(seed_for("rig", seed, split, scene)), cfg.rig_ranges)
    return Scene(town_index, np.stack(poses), times, jitter_rig(rig, rng, cfg))


def randomize_rig(rig: Rig, rng: np.random.Generator, ranges: tuple[tuple[str, float, float], ...]) -> Rig:
    """``rig`` changed by one draw of every ``(field, low, high)`` range (uniform), as a RigVariant."""
    values = {name: float(rng.uniform(low, high)) for name, low, high in ranges}
    return apply_variant(rig, RigVariant("randomized", "per-scene rig randomisation", **values))


def jitter_rig(rig: Rig, rng: np.random.Generator, cfg: SceneConfig) -> Rig:
    """Per-camera calibration jitter: height, rotation about the camera axes (pitch about x_c, yaw
    about y_c, roll about z_c) and focal length. The result is the scene's true calibration."""
    cams = []
    for cam in rig.cameras:
        pitch, yaw, roll = (
            np.radians(rng.normal(0, d)) for d in (cfg.jitter_pitch_deg, cfg.jitter_yaw_deg, cfg.jitter_roll_deg)
        )
        # rotation about camera axes x (pitch), y (yaw), z (roll): R = Ry(yaw) Rx(pitch) Rz(roll) in camera frame
        r_cam = rotation_from_euler(torch.tensor(roll), torch.tensor(yaw), torch.tensor(pitch)).double().numpy()
        e = cam.ego_T_cam.copy()
        e[:3, :3] = e[:3, :3] @ r_cam
        e[2, 3] += rng.normal(0, cfg.jitter_height_m)
        k = cam.intrinsics.copy()
        f = 1 + rng.normal(0, cfg.jitter_focal)
        k[0, 0] *= f
        k[1, 1] *= f
        cams.append(Camera(cam.name, k, e))
    return Rig(rig.name, rig.image_size_hw, tuple(cams))
