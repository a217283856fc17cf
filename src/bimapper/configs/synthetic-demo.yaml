# The embedded default: the tiny CPU model trained on the synthetic world (nuScenes rig) and
# evaluated on held-out towns. `bimapper demo` / `make demo` runs it end to end.
base: tiny-cpu.yaml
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
  line_width: 2  # 2 px at 0.375 m = 0.75 m, the paper's line width in metres (5 px at 0.15 m)
loss:
  # not the paper's loss (2.13 on every channel): in the 15-minute budget the crossings (1.2% of the
  # BEV pixels) were never predicted with it (IoU 0.0, also with 6.0 on ped_crossing; measured on
  # the earlier 0.3125 m grid); a lighter background and a heavy crossing weight make them
  # learnable (docs/PERFORMANCE.md)
  bev_class_pos_weight: {background: 1.0, ped_crossing: 20.0}
model:
  aml: {start_epoch: 2}
train:
  epochs: 10
  batch_size: 4
  lr: 0.001
  milestones: [9]  # one decay for the last epoch: the short run is still improving fast
  samples_per_epoch: 240
  val_samples: 16  # the per-epoch curve; the final evaluation uses all 80 held-out samples
  num_workers: 1
  log_every_n_steps: 10
  keep_checkpoints: last  # 184 MB each (15.3 M weights and their Adam state): 1.8 GB for all ten
