# The paper's Cam2BEV setting (SPEC sections 6, 7; docs/cam2bev.md): 4 cameras (rigs/cam2bev-1_FRLR),
# colour-coded semantic images in, road / vehicle / static out, on the Cam2BEV protocol grid
# (the label cropped to rows 61..542 and nearest-resized to 256 x 512: 0.137919219 m). Occluded
# cells (bev+occlusion labels) are ignored through the valid mask.
# GV MLP size this grid implies: the GV grid is 64 x 128 = 8192 cells, so with 128 x 256 inputs
# (8 x 16 = 128 features per channel at 1/16) each camera's MLP has 128 x 8192 + 8192 x 8192
# weights (~68 M), 273 M for the four cameras; the input size (128 x 256, the labels' 1:2 aspect
# at the paper's 128-pixel height) keeps layer 1 small, the hidden width follows the paper (= GV cells).
#   bimapper train --config cam2bev-paper --set data.root=/data/cam2bev/1_FRLR --out runs/cam2bev
base: paper.yaml
name: cam2bev-paper
data:
  dataset: cam2bev
  root: null  # the 1_FRLR folder holding train/ and val/
  rig: cam2bev-1_FRLR
  classes: cam2bev  # cam2bev-occluded: occluded cells as a 4th class instead
  image_size_hw: [128, 256]
  cam2bev:
    labels: bev+occlusion
grid:
  xbound: [-35.30732, 35.30732, 0.137919219]
  ybound: [-17.65366, 17.65366, 0.137919219]
model:
  aml:
    foreground: [road, vehicle]
train:
  epochs: 30
  batch_size: 4
