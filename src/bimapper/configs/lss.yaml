# Paper Table 1 baseline on the synthetic world at the paper size: Lift-Splat-Shoot (Philion & Fidler, ECCV 2020): categorical depth x context lifted with the calibration, sum-pooled.
# Same data, ground truth, BEV decoder, BCE loss, recipe and metrics as `synthetic` (docs/MODEL.md).
# On nuScenes / Cam2BEV: --config nuscenes-paper (or cam2bev-paper) --set model.name=lss --set model.aml.mode=off
base: synthetic.yaml
name: lss
model:
  name: lss
  aml: {mode: off}  # one stream: no mutual learning
