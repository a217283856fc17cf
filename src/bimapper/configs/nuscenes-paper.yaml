# The paper configuration on nuScenes (SPEC sections 4, 5, 7): paper model, 200 x 400 grid at
# 0.15 m, 5 px lines, Adam 1e-3 / StepLR 10 x 0.1 / 30 epochs (the schema's defaults).
# Set data.root to your nuScenes dataroot (docs/nuscenes.md), e.g.
#   bimapper prepare-gt --config nuscenes-paper --set data.root=/data/nuscenes --split train --workers 8
#   bimapper train --config nuscenes-paper --set data.root=/data/nuscenes --out runs/nuscenes-paper
base: paper.yaml
name: nuscenes-paper
data:
  dataset: nuscenes
  root: null  # your dataroot: samples/, maps/expansion/*.json (v1.3), v1.0-trainval/
  rig: nuscenes-n015  # camera order and names; calibration comes per sample from the devkit
  classes: nuscenes-map
  image_size_hw: [128, 352]
  nuscenes:
    version: v1.0-trainval
    splits: {train: train, val: val, test: val}
    # the LV stream's IPM source: the full-resolution image, as the paper (at the 128 x 352 model
    # image the 15-29 m range of CAM_FRONT spans about 6 image rows instead of about 37)
    ipm_size_hw: [900, 1600]
model:
  lv:
    ipm_sample_shape: [400, 800]  # the paper: IPM sampled at 400 x 800, area-downsampled to 128 x 352
train:
  batch_size: 4
  num_workers: 8
