# Paper Table 1 baseline, the demo's CPU budget: IPM(CB) (HDMapNet Table I): 1/4 image features warped onto the ego ground plane with K and the extrinsics.
# The demo's data, schedule and loss weights (synthetic-demo), so rows compare with `bimapper demo`.
base: synthetic-demo.yaml
name: ipm_cb-tiny
model:
  name: ipm_cb
  aml: {mode: off}  # one stream: no mutual learning
