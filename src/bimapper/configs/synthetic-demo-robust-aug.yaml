# synthetic-demo-robust (per-scene rig randomisation) plus geometry-consistent image augmentation
# (docs/ROBUSTNESS.md): every training sample's images resized by one factor in [0.85, 1.15] and
# cropped / padded back with K updated, which widens the focal lengths and principal points the model
# sees beyond the randomised rigs'. No BEV rotation: Bi-Mapper's calibration-free GV stream cannot see
# a rotated ego frame in the images, so for it a rotation is label noise; for the LV stream alone or
# the geometric baselines add --set "data.augment.bev_rotation_deg=[-10,10]".
base: synthetic-demo-robust.yaml
name: synthetic-demo-robust-aug
data:
  augment:
    enabled: true
    splits: [train]
    image_scale: [0.85, 1.15]
