# The embedded default: the synthetic world on the nuScenes rig and the paper's grids.
# Sections for the model and training are added by the engine; every key is declared in
# src/bimapper/config/schema.py and documented in docs/config.md.
name: synthetic-demo
seed: 0
data:
  dataset: synthetic
  rig: nuscenes-n015
  classes: nuscenes-map
  image_size_hw: [128, 352]
grid:
  xbound: [-30.0, 30.0, 0.15]
  ybound: [-15.0, 15.0, 0.15]
camplane:
  height: 1.0
  xbound: [-5.0, 5.0]
  zbound: [3.0, 29.0]
  ipm_shape: [128, 352]
  asl_shape: [32, 88]
