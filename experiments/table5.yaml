# Paper Table 5 (when GV starts teaching LV) on the synthetic world, demo budget: the paper's 5th /
# 8th / 12th of 30 epochs scaled to the demo's 10 epochs: 2 (the demo's own), 3 and 4 (0-based
# model.aml.start_epoch, rounded up from 1.7 / 2.7 / 4.0).
name: table5
description: "Paper Table 5: AML start epoch, scaled from 5 / 8 / 12 of 30 to 2 / 3 / 4 of 10."
base: synthetic-demo
reference: start2
seeds: [0, 1, 2]
variants:
  - {name: start2, set: [model.aml.start_epoch=2], paper: {miou: 37.9}}
  - {name: start3, set: [model.aml.start_epoch=3], paper: {miou: 36.6}}
  - {name: start4, set: [model.aml.start_epoch=4], paper: {miou: 34.4}}
