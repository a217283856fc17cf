# Paper Table 1 baseline on the synthetic world at the paper size: IPM(CB) (HDMapNet Table I): 1/4 image features warped onto the ego ground plane with K and the extrinsics.
# Same data, ground truth, BEV decoder, BCE loss, recipe and metrics as `synthetic` (docs/MODEL.md).
# On nuScenes / Cam2BEV: --config nuscenes-paper (or cam2bev-paper) --set model.name=ipm_cb --set model.aml.mode=off
base: synthetic.yaml
name: ipm_cb
model:
  name: ipm_cb
  aml: {mode: off}  # one stream: no mutual learning
