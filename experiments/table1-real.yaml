# Paper Table 1 on the realistic synthetic world (issue 35): every baseline, each Bi-Mapper stream
# alone, and Bi-Mapper, in the demo's budget, on `synthetic-real` (terrain, cast shadows, worn
# surfaces, weather and night, 2.5x traffic with pedestrians, braking pitch; docs/synthetic.md), each
# checkpoint also scored on the ten held-out rigs (the calibration shift of experiments/calibration-shift.yaml).
# Compare with experiments/table1.yaml (the flat world, same recipe and seeds).
#   bimapper experiment run experiments/table1-real.yaml && bimapper experiment report experiments/table1-real.yaml
name: table1-real
description: "Paper Table 1 rows on the realistic synthetic world (synthetic-real), demo budget, with the held-out rigs."
base: synthetic-real
seeds: [0, 1, 2]
reference: bimapper
split: val
robustness: {suites: [rigs], limit: 40}
variants:
  - {name: ipm_cb, config: [models/ipm_cb], paper: {divider: 38.6, ped_crossing: 19.3, boundary: 39.3, miou: 32.4}}
  - {name: vpn, config: [models/vpn], paper: {divider: 36.5, ped_crossing: 15.8, boundary: 35.6, miou: 29.3}}
  - {name: lss, config: [models/lss], paper: {divider: 38.3, ped_crossing: 14.9, boundary: 39.3, miou: 30.8}}
  - {name: hdmapnet, config: [models/hdmapnet], paper: {divider: 40.6, ped_crossing: 18.7, boundary: 39.5, miou: 32.9}}
  - {name: bevformer, config: [models/bevformer], paper: {divider: 42.1, ped_crossing: 23.8, boundary: 41.6, miou: 35.8}}
  - {name: gv_only, config: [models/gv_only]}
  - {name: lv_only, config: [models/lv_only]}
  - {name: bimapper, config: [models/bimapper], paper: {divider: 43.8, ped_crossing: 25.7, boundary: 44.2, miou: 37.9}}
