# Issue 35's training-budget axis on the realistic world: IPM(CB), LV-only and Bi-Mapper at the demo
# budget (1x: 24 training scenes, 10 epochs of 240 samples; the same runs as experiments/table1-real.yaml,
# shared) and at 4x (96 training scenes of the same 6 towns, 10 epochs of 960 samples: about four
# demo runs each; bimapper.config.budget). Each 4x row is paired with its own 1x row; whether a gap
# between methods closes, holds or opens as data grows is the difference of their rows
# (docs/RESULTS.md). 10x for Bi-Mapper and IPM(CB) is `budget: 10`, if compute allows.
#   bimapper experiment run experiments/budget-real.yaml && bimapper experiment report experiments/budget-real.yaml
name: budget-real
description: "IPM(CB), LV-only and Bi-Mapper at 1x and 4x the training samples, realistic world."
base: synthetic-real
seeds: [0, 1, 2]
split: val
variants:
  - {name: ipm_cb, config: [models/ipm_cb]}
  - {name: lv_only, config: [models/lv_only]}
  - {name: bimapper, config: [models/bimapper]}
  - {name: ipm_cb-4x, config: [models/ipm_cb], budget: 4, reference: ipm_cb}
  - {name: lv_only-4x, config: [models/lv_only], budget: 4, reference: lv_only}
  - {name: bimapper-4x, config: [models/bimapper], budget: 4, reference: bimapper}
