# Paper Table 8 in the demo's budget: the tiny CPU model on the synthetic world exported in the
# Cam2BEV 1_FRLR layout (4 semantic cameras; road / vehicle / static; occluded cells ignored), the
# synthetic-demo's towns, scenes and schedule. The grid is the Cam2BEV protocol's extent (the label
# cropped to rows 61..542) at half its resolution: 128 x 256 cells of 0.2758 m instead of 256 x 512
# of 0.1379 m, nearest-resampled the same way (docs/cam2bev.md), which keeps a run near the demo's cost.
# With no data.root the experiment runner exports the world itself (runs/experiments/_cache/);
# by hand: bimapper export-cam2bev --config cam2bev-demo --set data.dataset=synthetic
#   --set data.classes=nuscenes-map --out DIR, then --set data.root=DIR.
base: cam2bev-tiny.yaml
name: cam2bev-demo
seed: 0
data:
  synthetic:
    towns: {train: 6, val: 2, test: 2}
    scenes: {train: 24, val: 4, test: 4}
    frames: 20
grid:
  xbound: [-35.30732, 35.30732, 0.275838438]
  ybound: [-17.65366, 17.65366, 0.275838438]
model:
  aml: {start_epoch: 2}  # the paper's 5 of 30 scaled to 10 epochs, as in synthetic-demo
train:
  epochs: 10
  batch_size: 4
  lr: 0.001
  milestones: [9]
  samples_per_epoch: 240
  val_samples: 16
  num_workers: 1
  log_every_n_steps: 10
  keep_checkpoints: last
