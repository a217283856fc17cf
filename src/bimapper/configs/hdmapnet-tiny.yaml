# Paper Table 1 baseline, the demo's CPU budget: HDMapNet, camera branch (Li et al., ICRA 2022): per-camera MLP to a camera-frame top-down map, then the extrinsics.
# The demo's data, schedule and loss weights (synthetic-demo), so rows compare with `bimapper demo`.
base: synthetic-demo.yaml
name: hdmapnet-tiny
model:
  name: hdmapnet
  aml: {mode: off}  # one stream: no mutual learning
