# Paper Table 9 (the LV stream as an add-on) on the synthetic world, demo budget: LSS and HDMapNet
# alone (shared with table1's runs) and with Bi-Mapper's LV stream, ASL and AML in.
name: table9
description: "Paper Table 9: LSS and HDMapNet, alone and + LV stream (ASL + AML)."
base: synthetic-demo
seeds: [0, 1, 2]
variants:
  - {name: lss, config: [models/lss], paper: {miou: 30.8}}
  - {name: lss_lv, config: [models/lss-lv], paper: {miou: 37.4}, reference: lss}
  - {name: hdmapnet, config: [models/hdmapnet], paper: {miou: 32.9}}
  - {name: hdmapnet_lv, config: [models/hdmapnet-lv], paper: {miou: 36.9}, reference: hdmapnet}
