# The tiny CPU model: 6 cameras at 64 x 192, IPM 64 x 192, C = 32, BEV 80 x 160 over 60 x 30 m
# (0.375 m, so a 2 px line is the paper's 0.75 m exactly), so the GV grid is 20 x 40 and the
# camera-plane feature maps 16 x 48. The decoder widths are scaled with C (the paper decoder's
# 256 / 128 up path dominates CPU time otherwise). Both streams' trunks are RegNetX-400MF (timm
# regnetx_004) instead of the paper's EfficientNet-B0: it trains faster on the CPU (depthwise
# convolutions and SiLU train slowly there) to a similar held-out mIoU (docs/PERFORMANCE.md has the
# measured figures). The starting point for CPU demos and tests.
name: tiny-cpu
data:
  image_size_hw: [64, 192]
grid:
  xbound: [-30.0, 30.0, 0.375]
  ybound: [-15.0, 15.0, 0.375]
camplane:
  ipm_shape: [64, 192]
  asl_shape: [16, 48]
model:
  channels: 32
  encoder:
    name: regnetx_004
    pretrained: false  # CPU preset: nothing to download (the demo runs offline)
    drop_path_rate: 0.0
  lv:
    unet_channels: 32  # = C (the paper size's 128 is 2 C)
    dropout: 0.1
  decoder:
    widths: [32, 64, 128]
    up_channels: [64, 32]
