"""HDMapNet's instance-embedding and direction heads on the BEV decoder (issue 37; docs/MODEL.md,
"Vector maps"). Each head is an up path of its own (:class:`bimapper.models.decoder.UpPath`) from
the decoder's shared trunk, as HDMapNet's BEV encoder grows its embedding and direction branches:

* ``embedding (B, E, Y, X)``: a per-cell embedding trained with the discriminative loss
  (:func:`bimapper.losses.vector.discriminative_loss`) so that cells of one map element cluster;
* ``direction_logits (B, D + 1, Y, X)``: channel 0 "no line", channels 1..D the direction bins
  of :func:`bimapper.gt.raster.direction_bin` (bin k points at (k - 1) * 360 / D degrees from +x).
"""

from __future__ import annotations

import torch
from torch import nn

from bimapper.config import DecoderConfig, VectorHeadConfig
from bimapper.models.decoder import UpPath

__all__ = ["VectorHeads"]


class VectorHeads(nn.Module):
    """The two heads of the module docstring for a decoder built from ``decoder``."""

    def __init__(self, decoder: DecoderConfig, cfg: VectorHeadConfig) -> None:
        super().__init__()
        w1, _, w3 = decoder.widths
        self.embed = UpPath(w1, w3, tuple(decoder.up_channels), cfg.embedding_dim)
        self.direction = UpPath(w1, w3, tuple(decoder.up_channels), cfg.direction_bins + 1)

    def forward(self, x1: torch.Tensor, x3: torch.Tensor, size: tuple[int, int]) -> dict[str, torch.Tensor]:
        """Decoder trunk features (1/2 and 1/8) -> ``embedding`` and ``direction_logits`` at ``size``."""
        return {"embedding": self.embed(x1, x3, size), "direction_logits": self.direction(x1, x3, size)}
