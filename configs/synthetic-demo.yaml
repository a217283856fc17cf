# The embedded default: the tiny CPU model trained on the synthetic world (nuScenes rig) and
# evaluated on held-out towns. `bimapper demo` / `make demo` runs it end to end.
base: preset:tiny-cpu
name: synthetic-demo
seed: 0
data:
  dataset: synthetic
  rig: nuscenes-n015
  classes: nuscenes-map
  synthetic:
    towns: {train: 6, val: 2, test: 2}
    scenes: {train: 24, val: 4, test: 4}
    frames: 20
gt:
  line_width: 2  # 2 px at 0.3125 m = 0.62 m nominal, the closest to the paper's 0.75 m (5 px at 0.15 m)
model:
  aml: {start_epoch: 2}
train:
  epochs: 9
  batch_size: 4
  lr: 0.001
  milestones: [8]  # one decay for the last epoch: the short run is still improving fast
  samples_per_epoch: 240
  val_samples: 40
  num_workers: 1
  log_every_n_steps: 10
