"""IoU, HDMapNet protocol: argmax over all channels (background included) -> one-hot; per class,
intersections and unions summed over the whole split; ``IoU_c = I / (U + 1e-7)``; "all classes" =
the mean over the foreground classes. Also per distance band from the ego along x."""

from __future__ import annotations

from collections.abc import Sequence

import torch

__all__ = ["IoUAccumulator", "DEFAULT_BANDS", "WIDE_BAND", "bands_for"]

DEFAULT_BANDS = ((0.0, 10.0), (10.0, 20.0), (20.0, 30.0))  # |x| metres
WIDE_BAND = (30.0, 50.0)  # added where the grid reaches beyond 30 m (the 100 x 50 m range)


def bands_for(x_reach: float) -> tuple[tuple[float, float], ...]:
    """The distance bands of a grid reaching ``x_reach`` metres along x: 0-10, 10-20, 20-30, and 30-50 m
    beyond 30 m."""
    return DEFAULT_BANDS + ((WIDE_BAND,) if x_reach > DEFAULT_BANDS[-1][1] + 1e-6 else ())


class IoUAccumulator:
    """Split-level IoU. ``update(logits (B, K, Y, X), gt one-hot (B, K, Y, X), valid (B, Y, X) | None)``.

    ``x_centres`` (the grid's column centres, metres) enables IoU by ``bands`` of ``|x|``.
    """

    def __init__(
        self,
        num_classes: int,
        foreground: Sequence[int],
        x_centres: torch.Tensor | None = None,
        bands: Sequence[tuple[float, float]] = DEFAULT_BANDS,
    ) -> None:
        self.k = num_classes
        self.foreground = list(foreground)
        self.bands = list(bands) if x_centres is not None else []
        self.band_masks = [(x_centres.abs() >= lo) & (x_centres.abs() < hi) for lo, hi in self.bands]
        self.inter = torch.zeros(1 + len(self.bands), num_classes, dtype=torch.float64)
        self.union = torch.zeros_like(self.inter)

    def update(self, logits: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor | None = None) -> None:
        pred = torch.nn.functional.one_hot(logits.argmax(dim=1), self.k).permute(0, 3, 1, 2).bool()
        truth = gt.bool()
        masks = [None] + [m.to(pred.device) for m in self.band_masks]
        for i, band in enumerate(masks):
            keep = torch.ones_like(pred[:, 0]) if valid is None else valid.bool()
            if band is not None:
                keep = keep & band.view(1, 1, -1)
            p, t = pred & keep.unsqueeze(1), truth & keep.unsqueeze(1)
            self.inter[i] += (p & t).sum(dim=(0, 2, 3)).double().cpu()
            self.union[i] += (p | t).sum(dim=(0, 2, 3)).double().cpu()

    def compute(self) -> dict[str, float | list[float]]:
        """``iou`` per class (all K channels), ``miou`` over the foreground, and per band."""
        iou = self.inter / (self.union + 1e-7)
        out: dict[str, float | list[float]] = {"iou": iou[0].tolist(), "miou": float(iou[0, self.foreground].mean())}
        for i, (lo, hi) in enumerate(self.bands, start=1):
            out[f"miou_{lo:g}-{hi:g}m"] = float(iou[i, self.foreground].mean())
            out[f"iou_{lo:g}-{hi:g}m"] = iou[i].tolist()
        return out
