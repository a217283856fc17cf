# Paper Table 1 on the synthetic world: every baseline, each Bi-Mapper stream alone, and Bi-Mapper,
# in the demo's budget (synthetic-demo: tiny CPU model, 10 epochs, held-out towns, HDMapNet protocol).
# The paper's column is its nuScenes figure (IoU %), for orientation only: other data, other scale.
#   bimapper experiment run experiments/table1.yaml && bimapper experiment report experiments/table1.yaml
name: table1
description: "Paper Table 1 (nuScenes) rows on the synthetic world, demo budget."
base: synthetic-demo
seeds: [0, 1, 2]
reference: bimapper
split: val
variants:
  - {name: ipm_cb, config: [models/ipm_cb], paper: {divider: 38.6, ped_crossing: 19.3, boundary: 39.3, miou: 32.4}}
  - {name: vpn, config: [models/vpn], paper: {divider: 36.5, ped_crossing: 15.8, boundary: 35.6, miou: 29.3}}
  - {name: lss, config: [models/lss], paper: {divider: 38.3, ped_crossing: 14.9, boundary: 39.3, miou: 30.8}}
  - {name: hdmapnet, config: [models/hdmapnet], paper: {divider: 40.6, ped_crossing: 18.7, boundary: 39.5, miou: 32.9}}
  - {name: bevformer, config: [models/bevformer], paper: {divider: 42.1, ped_crossing: 23.8, boundary: 41.6, miou: 35.8}}
  - {name: gv_only, config: [models/gv_only]}
  - {name: lv_only, config: [models/lv_only]}
  - {name: bimapper, config: [models/bimapper], paper: {divider: 43.8, ped_crossing: 25.7, boundary: 44.2, miou: 37.9}}
