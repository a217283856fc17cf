# Issue 34: the demo recipe in fp32 and under bf16 autocast on the CPU (Lightning's bf16-mixed: the
# convolutions in bf16 through oneDNN, weights and optimiser in fp32), three seeds on one machine.
# train.threads=2 is what every CPU run here uses anyway; it is set in both rows so that the fp32 row
# is trained on this machine (its config hash differs from the tables' rows, whose records come from
# other machines) and the pair compares precision alone.
#   bimapper experiment run experiments/cpu-precision.yaml && bimapper experiment report experiments/cpu-precision.yaml
name: cpu-precision
description: "fp32 against bf16 autocast on the CPU, demo recipe, same machine, paired by seed."
base: synthetic-demo
seeds: [0, 1, 2]
reference: fp32
split: val
variants:
  - {name: fp32, set: [train.threads=2]}
  - {name: bf16, set: [train.threads=2, train.precision=bf16-mixed]}
