"""Named config presets shipped with the package (usable as ``--config preset:NAME`` or as a
``base: preset:NAME`` in a YAML file). Each is plain data laid over the defaults."""

from __future__ import annotations

from bimapper.registry import Registry

__all__ = ["PRESETS"]

PRESETS: Registry[dict] = Registry("config preset")

# The paper / nuScenes configuration is the schema's defaults.
PRESETS.register("paper", {"name": "paper"})

# A tiny CPU model: 6 cameras at 64 x 192, IPM 64 x 192, C = 32, BEV 80 x 160 over 60 x 30 m
# (0.375 m, so a 2 px line is the paper's 0.75 m exactly), so the GV grid is 20 x 40 and the
# camera-plane feature maps 16 x 48. The decoder widths are scaled with C (the paper decoder's
# 256 / 128 up path dominates CPU time otherwise). Both streams' trunks are RegNetX-400MF (timm
# regnetx_004) instead of the paper's EfficientNet-B0: on 2 CPU cores its forward + backward over
# 24 images of 64 x 192 is 2.2x faster (depthwise convolutions and SiLU train slowly on the CPU),
# and the demo's whole training step is about 1.6x faster, to a similar held-out mIoU
# (docs/PERFORMANCE.md).
PRESETS.register(
    "tiny-cpu",
    {
        "name": "tiny-cpu",
        "data": {"image_size_hw": [64, 192]},
        "grid": {"xbound": [-30.0, 30.0, 0.375], "ybound": [-15.0, 15.0, 0.375]},
        "camplane": {"ipm_shape": [64, 192], "asl_shape": [16, 48]},
        "model": {
            "channels": 32,
            "encoder": {"name": "regnetx_004"},
            "decoder": {"widths": [32, 64, 128], "up_channels": [64, 32]},
        },
    },
)

# The released code's Cam2BEV evaluation grid: the whole 604 x 964 label (70.6 x 44.2 m) squashed to
# 200 x 400 cells (0.1765 m along x, 0.2212 m along y). Not the Cam2BEV protocol; for comparison with
# the paper's 86.7 only (docs/cam2bev.md).
PRESETS.register(
    "cam2bev-reference",
    {
        "grid": {"xbound": [-35.30732, 35.30732, 0.17653660], "ybound": [-22.12201, 22.12201, 0.2212201]},
    },
)
