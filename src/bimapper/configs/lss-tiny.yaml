# Paper Table 1 baseline, the demo's CPU budget: Lift-Splat-Shoot (Philion & Fidler, ECCV 2020): categorical depth x context lifted with the calibration, sum-pooled.
# The demo's data, schedule and loss weights (synthetic-demo), so rows compare with `bimapper demo`.
base: synthetic-demo.yaml
name: lss-tiny
model:
  name: lss
  aml: {mode: off}  # one stream: no mutual learning
