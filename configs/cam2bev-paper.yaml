# The paper's Cam2BEV setting (SPEC sections 6, 7): 4 cameras (rigs/cam2bev-1_FRLR), road / vehicle /
# static, the Cam2BEV protocol grid (256 x 512 at 0.137919219 m). The Cam2BEV dataset loader is
# not in the project yet; this file is the complete configuration for it.
# GV MLP size this grid implies: the GV grid is 64 x 128 = 8192 cells, so with 128 x 256 inputs
# (8 x 16 = 128 features per channel at 1/16) each camera's MLP has 128 x 8192 + 8192 x 8192
# weights (~68 M), 273 M for the four cameras; the input size is chosen to keep layer 1 small.
base: preset:paper
name: cam2bev-paper
data:
  dataset: cam2bev
  rig: cam2bev-1_FRLR
  classes: cam2bev
  image_size_hw: [128, 256]
grid:
  xbound: [-35.30732, 35.30732, 0.137919219]
  ybound: [-17.65366, 17.65366, 0.137919219]
model:
  aml:
    foreground: [road, vehicle]
train:
  epochs: 30
  batch_size: 4
