# Issue 36's memory on the realistic world (issue 35's synthetic-real: terrain, cast shadows, worn
# surfaces, weather and night, 2.5x traffic with pedestrians, braking pitch), 60 x 30 m, demo budget:
# the rows of experiments/temporal.yaml whose memory is measured on the flat world, single frame
# against the ConvGRU memory trained on 5 runs per scene (model.temporal.seq_split=5, as that file's
# memory rows). Every checkpoint is also scored under frame_lost and camera_crash (first 40 val
# samples, streamed in order with the memory carried). The single-frame rows differ from
# experiments/table1-real.yaml's in the robustness suite they are scored under, so they train anew.
#   bimapper experiment run experiments/temporal-real.yaml && bimapper experiment report experiments/temporal-real.yaml
name: temporal-real
description: "Single frame against a streaming BEV memory, realistic world, 60 x 30 m, demo budget."
base: synthetic-real
seeds: [0, 1, 2]
split: val
robustness: {suites: [corruptions], corruptions: [frame_lost, camera_crash], limit: 40}
variants:
  - {name: bimapper, config: [models/bimapper]}
  - {name: bimapper-memory, config: [models/bimapper], set: [model.temporal.enabled=true, model.temporal.seq_split=5], reference: bimapper}
  - {name: lv_only_ground, config: [models/lv_only], set: [camplane.surface=ground]}
  - {name: lv_only_ground-memory, config: [models/lv_only], set: [camplane.surface=ground, model.temporal.enabled=true, model.temporal.seq_split=5], reference: lv_only_ground}
  - {name: ipm_cb, config: [models/ipm_cb]}
  - {name: ipm_cb-memory, config: [models/ipm_cb], set: [model.temporal.enabled=true, model.temporal.seq_split=5], reference: ipm_cb}
