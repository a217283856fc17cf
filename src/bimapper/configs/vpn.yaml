# Paper Table 1 baseline on the synthetic world at the paper size: VPN (Pan et al., RA-L 2020): per-camera view-relation MLP (ReLU after both layers), views summed, no camera geometry.
# Same data, ground truth, BEV decoder, BCE loss, recipe and metrics as `synthetic` (docs/MODEL.md).
# On nuScenes / Cam2BEV: --config nuscenes-paper (or cam2bev-paper) --set model.name=vpn --set model.aml.mode=off
base: synthetic.yaml
name: vpn
model:
  name: vpn
  aml: {mode: off}  # one stream: no mutual learning
