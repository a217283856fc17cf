# Paper Table 3 (module ablation) on the synthetic world, demo budget: GV + LV fused with the
# segmentation loss only, + ASL, + ASL + AML (= Bi-Mapper, shared with table1's run).
name: table3
description: "Paper Table 3: ASL and AML ablation, demo budget."
base: synthetic-demo
reference: baseline
seeds: [0, 1, 2]
variants:
  - {name: baseline, set: [model.asl.enabled=false, model.aml.mode=off], paper: {divider: 40.1, ped_crossing: 22.2, boundary: 39.7, miou: 34.0}}
  - {name: asl, set: [model.aml.mode=off], paper: {divider: 43.0, ped_crossing: 24.7, boundary: 42.9, miou: 36.9}}
  - {name: asl_aml, config: [models/bimapper], paper: {divider: 43.8, ped_crossing: 25.7, boundary: 44.2, miou: 37.9}}
