# The paper-size Bi-Mapper (the nuScenes configuration: 6 x 128 x 352 images, BEV 200 x 400 at
# 0.15 m, C = 64, the paper's training recipe) on the synthetic world. GPU work in practice: one
# training sample takes about 5 s on 2 CPU cores (docs/PERFORMANCE.md).
base: paper.yaml
name: synthetic
data:
  dataset: synthetic
  rig: nuscenes-n015
  classes: nuscenes-map
  image_size_hw: [128, 352]
  synthetic:
    towns: {train: 32, val: 8, test: 8}
    scenes: {train: 700, val: 150, test: 150}
    frames: 40
    ipm_size_hw: [450, 800]  # full-resolution-like IPM source, as the paper's 400 x 800 IPM sampling
model:
  lv:
    ipm_sample_shape: [400, 800]
train:
  epochs: 30
  batch_size: 4
  lr: 0.001
  milestones: [10]
