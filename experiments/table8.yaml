# Paper Table 8 (Cam2BEV) on the synthetic world exported in the Cam2BEV 1_FRLR layout (4 semantic
# cameras, road / vehicle / static, occluded cells ignored), demo budget (cam2bev-demo: the tiny CPU
# model, 10 epochs, held-out towns, the Cam2BEV protocol extent at half resolution). The runner
# exports each seed's world once (runs/experiments/_cache/cam2bev-seed<k>-<key>). The paper's
# column is its Cam2BEV figure (IoU %), for orientation only.
#   bimapper experiment run experiments/table8.yaml && bimapper experiment report experiments/table8.yaml
name: table8
description: "Paper Table 8 (Cam2BEV) rows on the synthetic world's Cam2BEV export, demo budget."
base: cam2bev-demo
seeds: [0, 1, 2]
reference: bimapper
split: val
variants:
  - {name: ipm_cb, config: [models/ipm_cb], paper: {road: 39.1, vehicle: 33.7, static: 56.1, miou: 43.0}}
  - {name: lss, config: [models/lss], paper: {road: 97.1, vehicle: 56.5, static: 94.3, miou: 82.6}}
  - {name: vpn, config: [models/vpn], paper: {road: 52.4, vehicle: 31.0, static: 67.6, miou: 50.3}}
  - {name: hdmapnet, config: [models/hdmapnet], paper: {road: 39.6, vehicle: 1.0, static: 66.1, miou: 35.6}}
  - {name: bimapper, config: [models/bimapper], paper: {road: 97.7, vehicle: 67.5, static: 95.0, miou: 86.7}}
