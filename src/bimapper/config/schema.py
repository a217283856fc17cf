"""The typed configuration tree. Defaults are the paper / nuScenes configuration (SPEC sections 2, 4).

Each section is a dataclass; later parts of the project add their sections (model, training,
evaluation) here, so every key of every YAML file under ``configs/`` is declared in one place.
docs/config.md explains the keys.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from bimapper.data.classes import CLASS_SETS
from bimapper.errors import ConfigError
from bimapper.geometry import BEVGrid, CameraPlaneGrid

__all__ = ["Config", "DataConfig", "GridConfig", "CamPlaneConfig"]


@dataclass
class GridConfig:
    """The output BEV grid: ``(min, max, res)`` in metres along ego x (columns) and y (rows)."""

    xbound: tuple[float, float, float] = (-30.0, 30.0, 0.15)
    ybound: tuple[float, float, float] = (-15.0, 15.0, 0.15)

    def build(self) -> BEVGrid:
        return BEVGrid(self.xbound, self.ybound)

    def validate(self, key: str) -> None:
        try:
            grid = self.build()
        except ConfigError as exc:  # the message starts with the field name (xbound / ybound)
            raise ConfigError(f"{key}.{exc}") from None
        grid.check_divisible(8, f"{key} (output grid, model strides)")


@dataclass
class CamPlaneConfig:
    """The LV camera plane ``y_c = height``; x_c along rows, z_c along columns (metres)."""

    height: float = 1.0
    xbound: tuple[float, float] = (-5.0, 5.0)
    zbound: tuple[float, float] = (3.0, 29.0)
    ipm_shape: tuple[int, int] = (128, 352)  # (Xc, Zc) cells of the IPM image fed to the LV encoder
    asl_shape: tuple[int, int] = (32, 88)  # (Xc, Zc) cells of the ASL / LV feature grid

    def ipm_grid(self) -> CameraPlaneGrid:
        return CameraPlaneGrid(self.height, self.xbound, self.zbound, self.ipm_shape)

    def asl_grid(self) -> CameraPlaneGrid:
        return CameraPlaneGrid(self.height, self.xbound, self.zbound, self.asl_shape)

    def validate(self, key: str) -> None:
        try:
            self.ipm_grid()
            self.asl_grid()
        except ConfigError as exc:
            raise ConfigError(f"{key}: {exc}") from None
        for name, (xs, zs) in (("ipm_shape", self.ipm_shape), ("asl_shape", self.asl_shape)):
            if xs < 1 or zs < 1:
                raise ConfigError(f"{key}.{name}: cell counts must be positive, got {(xs, zs)}")


@dataclass
class DataConfig:
    """Which dataset, rig and label set; the model input image size."""

    dataset: Literal["synthetic", "nuscenes", "cam2bev"] = "synthetic"
    root: str | None = None  # dataset folder (nuScenes dataroot, Cam2BEV root); unused for synthetic
    rig: str = "nuscenes-n015"  # a bundled rig name or a rig JSON path (docs/rigs.md)
    classes: str = "nuscenes-map"  # a class set of bimapper.data.classes
    image_size_hw: tuple[int, int] = (128, 352)  # model input (H, W); K is rescaled to it

    def validate(self, key: str) -> None:
        if self.classes not in CLASS_SETS:
            raise ConfigError(f"{key}.classes: unknown class set '{self.classes}'; known: {', '.join(CLASS_SETS)}")
        if min(self.image_size_hw) < 1:
            raise ConfigError(f"{key}.image_size_hw: expected positive (H, W), got {self.image_size_hw}")


@dataclass
class Config:
    """The root of the tree: one experiment."""

    name: str = "default"
    seed: int = 0
    data: DataConfig = field(default_factory=DataConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    camplane: CamPlaneConfig = field(default_factory=CamPlaneConfig)
