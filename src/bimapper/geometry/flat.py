"""The yaw-only ego frame that map ground truth and the map pictures use (numpy, float64).

HDMapNet's protocol draws the map in a gravity-aligned ego frame: the pose's yaw and its x, y
translation, with pitch, roll and z dropped (docs/ground_truth.md). :class:`FlatPose` is that frame,
written once: its rotation, the point mappings both ways, and the same mappings as shapely
``affine_transform`` coefficients.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["FlatPose", "yaw_of"]


def yaw_of(global_T_ego: np.ndarray) -> float:
    """Yaw of a ``(4, 4)`` pose (rotation about global z of the ego x axis), radians."""
    return math.atan2(global_T_ego[1, 0], global_T_ego[0, 0])


@dataclass(frozen=True)
class FlatPose:
    """The yaw-only part of a pose ``global_T_ego``: ``global = R(yaw) ego + (tx, ty)``."""

    yaw: float
    tx: float
    ty: float

    @classmethod
    def of(cls, global_T_ego: np.ndarray) -> FlatPose:
        """The flat pose of a ``(4, 4)`` ``global_T_ego`` (pitch, roll and z dropped)."""
        return cls(yaw_of(global_T_ego), float(global_T_ego[0, 3]), float(global_T_ego[1, 3]))

    @property
    def cos_sin(self) -> tuple[float, float]:
        return math.cos(self.yaw), math.sin(self.yaw)

    def to_global(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat-ego ``(x, y)`` arrays (any shape) -> global ``(x, y)``."""
        c, s = self.cos_sin
        return c * x - s * y + self.tx, s * x + c * y + self.ty

    def to_ego(self, xy: np.ndarray) -> np.ndarray:
        """Global ``(P, 2)`` -> flat-ego ``(P, 2)``: ``R(-yaw) (p - t)``."""
        c, s = self.cos_sin
        dx, dy = xy[:, 0] - self.tx, xy[:, 1] - self.ty
        return np.stack([c * dx + s * dy, -s * dx + c * dy], -1)

    def to_global_affine(self) -> list[float]:
        """Shapely ``affine_transform`` coefficients ``[a, b, d, e, xoff, yoff]`` of flat ego -> global."""
        c, s = self.cos_sin
        return [c, -s, s, c, self.tx, self.ty]

    def to_ego_affine(self) -> list[float]:
        """Shapely ``affine_transform`` coefficients of global -> flat ego."""
        c, s = self.cos_sin
        return [c, s, -s, c, -(c * self.tx + s * self.ty), -(-s * self.tx + c * self.ty)]
