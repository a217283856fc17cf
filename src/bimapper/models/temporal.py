"""A BEV memory between the fused BEV features and the decoder (issue 36; docs/MODEL.md).

Per frame: the previous step's state, warped into the current ego frame
(:func:`bimapper.geometry.bev_warp.warp_bev`, cells the previous grid never covered zeroed), is
fused with the current features by

* ``convgru``: a convolutional GRU (StreamMapNet's memory): ``z = sigmoid(W_z [x, h])``,
  ``r = sigmoid(W_r [x, h])``, ``n = tanh(W_n [x, r * h])``, ``h' = (1 - z) * h + z * n``, where
  the state is invalid the update is forced to ``h' = n`` with a zero state there (the 3 x 3
  convolutions still see remembered neighbours one cell away);
* ``concat``: BEVDet4D's alignment and concatenation, ``h' = conv([x, h])`` (a 3 x 3 convolution
  back to C channels).

The output is the new state. The decoder reads the state itself (StreamMapNet), or with
``residual`` the current features plus a 1 x 1 convolution of the state, initialised to zero
(:meth:`BEVMemory.read`): a memory model then starts as its single-frame model, its decoder seeing
the same features, and the memory adds only what training finds it worth. State goes in and out
explicitly (no hidden buffers): ``forward(x, state, prev_T_cur, reset)``; ``reset (B,)`` bool
starts a scene afresh (first frame, a scene change, a pose jump or time gap beyond the configured
bound), as does ``state=None``. :meth:`BEVMemory.clip` runs a clip of T frames the same way, so
streaming frame by frame equals the clip forward.
"""

from __future__ import annotations

import torch
from torch import nn

from bimapper.geometry import BEVGrid
from bimapper.geometry.bev_warp import warp_bev

__all__ = ["BEVMemory", "MEMORY_KINDS"]

MEMORY_KINDS = ("convgru", "concat")


class BEVMemory(nn.Module):
    """The memory of the module docstring on ``grid`` (the features' grid) with ``channels`` C."""

    def __init__(self, channels: int, grid: BEVGrid, kind: str = "convgru", residual: bool = False) -> None:
        super().__init__()
        if kind not in MEMORY_KINDS:
            raise ValueError(f"model.temporal.kind: expected one of {MEMORY_KINDS}, got {kind!r}")
        self.grid, self.kind, self.channels = grid, kind, channels
        if kind == "convgru":
            self.gates = nn.Conv2d(2 * channels, 2 * channels, 3, padding=1)
            self.candidate = nn.Conv2d(2 * channels, channels, 3, padding=1)
        else:
            self.fuse = nn.Conv2d(2 * channels, channels, 3, padding=1)
        self.residual = residual
        if residual:
            self.out = nn.Conv2d(channels, channels, 1)
            nn.init.zeros_(self.out.weight)
            nn.init.zeros_(self.out.bias)

    def forward(
        self,
        x: torch.Tensor,
        state: torch.Tensor | None,
        prev_T_cur: torch.Tensor | None,
        reset: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """The new state ``(B, C, Y, X)`` from features ``x (B, C, Y, X)``, the previous ``state`` (or
        None), the ground-plane relative pose ``prev_T_cur (B, 3, 3)`` and ``reset (B,)`` bool."""
        b, c, ny, nx = x.shape
        assert c == self.channels and (ny, nx) == self.grid.shape, f"memory: features {tuple(x.shape)}"
        if state is None:
            h = torch.zeros_like(x)
            valid = torch.zeros(b, 1, ny, nx, dtype=torch.bool, device=x.device)
        else:
            h, valid = warp_bev(state, prev_T_cur, self.grid)
            if reset is not None:
                keep = ~reset.to(x.device).view(b, 1, 1, 1)
                h, valid = h * keep.to(h.dtype), valid & keep
        if self.kind == "concat":
            return self.fuse(torch.cat([x, h], 1))
        z, r = torch.sigmoid(self.gates(torch.cat([x, h], 1))).chunk(2, 1)
        n = torch.tanh(self.candidate(torch.cat([x, r * h], 1)))
        z = torch.where(valid, z, torch.ones_like(z))  # nothing remembered there: take the candidate
        return (1 - z) * h + z * n

    def read(self, x: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """The features ``(B, C, Y, X)`` the decoder reads from the current features ``x`` and the new
        ``state`` of :meth:`forward`: the state, or with ``residual`` ``x + W_o state``."""
        return x + self.out(state) if self.residual else state

    def clip(self, xs: torch.Tensor, prev_T_cur: torch.Tensor, reset: torch.Tensor) -> torch.Tensor:
        """States ``(B, T, C, Y, X)`` of a clip ``xs (B, T, C, Y, X)`` with ``prev_T_cur (B, T, 3, 3)``
        (frame t relative to t - 1; frame 0's unused) and ``reset (B, T)``; frame 0 starts afresh."""
        state, out = None, []
        for t in range(xs.shape[1]):
            state = self(xs[:, t], state, prev_T_cur[:, t] if t else None, reset[:, t] if t else None)
            out.append(state)
        return torch.stack(out, 1)
