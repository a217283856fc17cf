# Paper Table 6 (mutual-learning loss) on the synthetic world, demo budget: S = synchronous,
# A = asynchronous (the paper has no asynchronous L2 row).
name: table6
description: "Paper Table 6: L2 / KL / CE mutual-learning losses, synchronous (S) and asynchronous (A)."
base: synthetic-demo
reference: ce_a
seeds: [0, 1, 2]
variants:
  - {name: l2_s, set: [model.aml.loss=l2, model.aml.mode=synchronous], paper: {miou: 35.7}}
  - {name: kl_s, set: [model.aml.loss=kl, model.aml.mode=synchronous], paper: {miou: 37.0}}
  - {name: kl_a, set: [model.aml.loss=kl], paper: {miou: 37.3}}
  - {name: ce_s, set: [model.aml.mode=synchronous], paper: {miou: 36.9}}
  - {name: ce_a, config: [models/bimapper], paper: {miou: 37.9}}
