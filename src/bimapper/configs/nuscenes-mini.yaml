# The tiny CPU model on nuScenes v1.0-mini (or on `bimapper export-nuscenes` output): a smoke test
# of the whole nuScenes path on a laptop. Set data.root (docs/nuscenes.md).
base: tiny-cpu.yaml
name: nuscenes-mini
data:
  dataset: nuscenes
  root: null
  rig: nuscenes-n015
  classes: nuscenes-map
  nuscenes:
    version: v1.0-mini
    splits: {train: mini_train, val: mini_val, test: mini_val}
gt:
  line_width: 2  # 0.75 m at the tiny preset's 0.375 m, the paper's width in metres
train:
  epochs: 2
  batch_size: 2
  num_workers: 2
