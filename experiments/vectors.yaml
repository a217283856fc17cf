# Issue 37's evidence on today's (flat) world, 60 x 30 m, demo budget: each model's polylines from the
# vectoriser alone (the segmentation rows are Table 1's configurations; `require` trains them again where
# the earlier records were made before the vector metrics) against HDMapNet's
# instance-embedding and direction heads trained with it (model.vector; docs/MODEL.md, "Vector maps").
# Reported: MapTR's vector AP per class and threshold and its mAP, HDMapNet's own AP, and the raster
# mIoU of the same checkpoints (do the heads cost segmentation? the `vs reference` column).
#   bimapper experiment run experiments/vectors.yaml && bimapper experiment report experiments/vectors.yaml
name: vectors
description: "Vector maps: the vectoriser against HDMapNet's instance and direction heads, flat world, demo budget."
base: synthetic-demo
seeds: [0, 1, 2]
split: val
require: [vector.hdmapnet]
variants:
  - {name: bimapper, config: [models/bimapper]}
  - {name: bimapper-heads, config: [models/bimapper], set: [model.vector.enabled=true], reference: bimapper}
  - {name: lv_only, config: [models/lv_only]}
  - {name: lv_only-heads, config: [models/lv_only], set: [model.vector.enabled=true], reference: lv_only}
  - {name: ipm_cb, config: [models/ipm_cb]}
  - {name: ipm_cb-heads, config: [models/ipm_cb], set: [model.vector.enabled=true], reference: ipm_cb}
  - {name: hdmapnet, config: [models/hdmapnet]}
  - {name: hdmapnet-heads, config: [models/hdmapnet], set: [model.vector.enabled=true], reference: hdmapnet}
