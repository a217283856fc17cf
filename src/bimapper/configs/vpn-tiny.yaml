# Paper Table 1 baseline, the demo's CPU budget: VPN (Pan et al., RA-L 2020): per-camera view-relation MLP (ReLU after both layers), views summed, no camera geometry.
# The demo's data, schedule and loss weights (synthetic-demo), so rows compare with `bimapper demo`.
base: synthetic-demo.yaml
name: vpn-tiny
model:
  name: vpn
  aml: {mode: off}  # one stream: no mutual learning
