"""What every dataset adapter offers (a structural ``typing.Protocol``, checked by the registry's tests)."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

__all__ = ["BEVDataset"]


@runtime_checkable
class BEVDataset(Protocol):
    """A split of a dataset in the batch schema (docs/conventions.md).

    ``__getitem__(i)`` is one sample: torch tensors without a batch axis (``images (N, 3, H, W)``
    uint8, ``intrinsics (N, 3, 3)``, ``ego_T_cam (N, 4, 4)``, ``ego_pose (4, 4)`` float64, ...) and
    ``meta``. ``sample_geometry(i)`` is the same sample without images (and without targets): the
    calibration, pose and ``meta`` that map ground truth needs, as torch tensors too, without reading
    any image.
    """

    def __len__(self) -> int: ...

    def __getitem__(self, i: int) -> dict[str, Any]: ...

    def sample_geometry(self, i: int) -> dict[str, Any]: ...
