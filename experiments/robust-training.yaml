# Issue 17's calibration-robust training: the demo Bi-Mapper trained on the nominal rig, with per-scene
# rig randomisation (synthetic-demo-robust), and with randomisation plus geometry-consistent image
# augmentation (synthetic-demo-robust-aug: image scale 0.85-1.15 with K updated), each scored on the
# held-out towns with the nominal rig and with the held-out rigs of calibration-shift.
#   bimapper experiment run experiments/robust-training.yaml && bimapper experiment report experiments/robust-training.yaml
name: robust-training
description: "Rig randomisation and image augmentation against the plain recipe, on held-out rigs, demo budget."
base: synthetic-demo
seeds: [0, 1, 2]
reference: bimapper
split: val
robustness: {suites: [rigs], limit: 40}
variants:
  - {name: bimapper, config: [models/bimapper]}
  - {name: bimapper_rand, config: [synthetic-demo-robust, models/bimapper]}
  - {name: bimapper_rand_aug, config: [synthetic-demo-robust-aug, models/bimapper]}
