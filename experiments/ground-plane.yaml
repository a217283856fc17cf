# Issue 17's geometry question: does the LV stream carry over to other rigs when its grid lies on the
# road (camplane.surface: ground) instead of the paper's plane 1 m below each camera? Each row is
# trained on the nominal rig and scored on the held-out rigs of calibration-shift (the correct
# calibration given); LV-only separates the LV geometry from the calibration-free GV stream.
# The paper-plane rows are calibration-shift's runs (shared by config hash).
#   bimapper experiment run experiments/ground-plane.yaml && bimapper experiment report experiments/ground-plane.yaml
name: ground-plane
description: "Paper plane vs ground plane for the LV stream, on held-out rigs, demo budget."
base: synthetic-demo
seeds: [0, 1, 2]
reference: lv_only
split: val
robustness: {suites: [rigs], limit: 40}
variants:
  - {name: lv_only, config: [models/lv_only]}
  - {name: lv_only_ground, config: [models/lv_only], set: [camplane.surface=ground]}
  - {name: bimapper, config: [models/bimapper]}
  - {name: bimapper_ground, config: [models/bimapper], set: [camplane.surface=ground]}
  # the same two with the training rigs randomised (synthetic-demo-robust's ranges; the held-out towns
  # keep the nominal rig): can a geometry that follows the rig and a training set of many rigs together
  # keep the nominal mIoU and the held-out rigs within 3 points (issue 17's target)?
  - {name: lv_only_ground_rand, config: [synthetic-demo-robust, models/lv_only], set: [camplane.surface=ground]}
  - {name: bimapper_ground_rand, config: [synthetic-demo-robust, models/bimapper], set: [camplane.surface=ground]}
