# The tiny CPU model on Cam2BEV data (or `bimapper export-cam2bev` output), Cam2BEV protocol grid:
# a smoke test of the whole Cam2BEV path on a laptop. The GV hidden width is cut to 256
# (the 8192-cell GV grid would otherwise need a 67 M-weight layer per camera).
base: [tiny-cpu.yaml, cam2bev-paper.yaml]
name: cam2bev-tiny
data:
  image_size_hw: [64, 128]
model:
  encoder:
    pretrained: false  # cam2bev-paper (laid over tiny-cpu) asks for ImageNet weights; this CPU preset does not
  gv:
    hidden: 256
train:
  epochs: 2
  batch_size: 2
  num_workers: 1
