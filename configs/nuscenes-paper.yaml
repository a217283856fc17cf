# The paper configuration on nuScenes (SPEC sections 4, 5, 7). The data and training sections are
# completed by the nuScenes and engine work; the model is the schema's defaults.
base: preset:paper
name: nuscenes-paper
data:
  dataset: nuscenes
  rig: nuscenes-n015
  classes: nuscenes-map
  image_size_hw: [128, 352]
model:
  lv:
    ipm_sample_shape: [400, 800]  # the paper: IPM sampled at 400 x 800, area-downsampled to 128 x 352
