# Paper Table 4 (mutual-learning schedule) on the synthetic world, demo budget.
name: table4
description: "Paper Table 4: LV-teacher, GV-teacher, synchronous and asynchronous mutual learning."
base: synthetic-demo
reference: asynchronous
seeds: [0, 1, 2]
variants:
  - {name: lv_teacher, set: [model.aml.mode=lv_teacher], paper: {divider: 42.8, ped_crossing: 24.0, boundary: 42.6, miou: 36.5}}
  - {name: gv_teacher, set: [model.aml.mode=gv_teacher], paper: {divider: 42.7, ped_crossing: 23.6, boundary: 43.1, miou: 36.5}}
  - {name: synchronous, set: [model.aml.mode=synchronous], paper: {divider: 42.9, ped_crossing: 23.9, boundary: 43.9, miou: 36.5}}
  - {name: asynchronous, config: [models/bimapper], paper: {divider: 43.8, ped_crossing: 25.7, boundary: 44.2, miou: 37.9}}
