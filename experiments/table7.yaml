# Paper Table 7 (fusion of the two streams) on the synthetic world, demo budget.
name: table7
description: "Paper Table 7: concatenation and GV / LV fusion weights."
base: synthetic-demo
reference: gv1_lv0.1
seeds: [0, 1, 2]
variants:
  - {name: concat, set: [model.fusion.mode=concat], paper: {miou: 35.7}}
  - {name: gv1_lv1, set: [model.fusion.gv_weight=1.0, model.fusion.lv_weight=1.0], paper: {miou: 32.8}}
  - {name: gv0.1_lv1, set: [model.fusion.gv_weight=0.1, model.fusion.lv_weight=1.0], paper: {miou: 34.0}}
  - {name: gv1_lv0.1, config: [models/bimapper], paper: {miou: 37.9}}
