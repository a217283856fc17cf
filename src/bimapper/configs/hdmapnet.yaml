# Paper Table 1 baseline on the synthetic world at the paper size: HDMapNet, camera branch (Li et al., ICRA 2022): per-camera MLP to a camera-frame top-down map, then the extrinsics.
# Same data, ground truth, BEV decoder, BCE loss, recipe and metrics as `synthetic` (docs/MODEL.md).
# On nuScenes / Cam2BEV: --config nuscenes-paper (or cam2bev-paper) --set model.name=hdmapnet --set model.aml.mode=off
base: synthetic.yaml
name: hdmapnet
model:
  name: hdmapnet
  aml: {mode: off}  # one stream: no mutual learning
