# Issue 36's evidence on today's (flat) world, 60 x 30 m: single frame against a BEV memory
# (model.temporal: the ConvGRU over the previous frame's warped state, or BEVDet4D's concatenation),
# trained in streaming order; `-residual`: the decoder reads the features plus a zero-initialised
# 1 x 1 convolution of the state, so the memory model starts as the single-frame one; `-stream`: the
# single-frame model trained in that streaming order (the control for the order itself); `-split`:
# the training scenes cut into 5 runs of 4 frames dealt in random order (model.temporal.seq_split),
# so a stretch of batches mixes five times as many scenes; evaluation still streams whole scenes. The
# memory rows of Bi-Mapper, ground-plane LV-only and the wide range train so (seq_split=5): IPM(CB)'s
# whole-scene memory rows showed that order costing the single frame 5 points (docs/RESULTS.md). Every
# checkpoint is also scored under the robustness suite's frame_lost and camera_crash (first 40 val
# samples; a temporal model streams them in order, its memory carried). The `-wide` rows layer
# configs/wide-range.yaml (100 x 50 m at 0.25 m, StreamMapNet's range; IoU by band adds 30-50 m,
# the vector AP uses StreamMapNet's thresholds 1.0 / 1.5 / 2.0 m).
# `-tuned` (added 2026-12-22): the memory model started from its single-frame row's finished run of
# the same seed (train.init_from=variant:...), the image encoder and view transform (`gv`) kept
# fixed, so only the BEV merge, the memory and the decoder train in the streaming order: the memory
# rows' restarted-every-frame scores (results/temporal-reset/) showed training the whole model in
# that order costing the single frame more than the memory gives back. It trains 10 epochs on top of
# the single frame's 10; `ipm_cb-wide-tuned` is its control: the single frame trained on the same
# way (from its run, gv fixed, 10 more epochs, shuffled batches), so extra training is not read as memory;
# `ipm_cb-tuned` is the same control at 60 x 30 m for `ipm_cb-memory-tuned`.
#   bimapper experiment run experiments/temporal.yaml && bimapper experiment report experiments/temporal.yaml
name: temporal
description: "Single frame against a streaming BEV memory, flat world, 60 x 30 m and 100 x 50 m, demo budget."
base: synthetic-demo
seeds: [0, 1, 2]
split: val
robustness: {suites: [corruptions], corruptions: [frame_lost, camera_crash], limit: 40}
variants:
  - {name: bimapper, config: [models/bimapper]}
  - {name: bimapper-memory, config: [models/bimapper], set: [model.temporal.enabled=true, model.temporal.seq_split=5], reference: bimapper}
  - {name: bimapper-memory-residual, config: [models/bimapper], set: [model.temporal.enabled=true, model.temporal.residual=true, model.temporal.seq_split=5], reference: bimapper}
  - {name: bimapper-concat, config: [models/bimapper], set: [model.temporal.enabled=true, model.temporal.seq_split=5, model.temporal.kind=concat], reference: bimapper}
  - {name: lv_only_ground, config: [models/lv_only], set: [camplane.surface=ground]}
  - {name: lv_only_ground-memory, config: [models/lv_only], set: [camplane.surface=ground, model.temporal.enabled=true, model.temporal.seq_split=5], reference: lv_only_ground}
  - {name: ipm_cb, config: [models/ipm_cb]}
  - {name: ipm_cb-memory, config: [models/ipm_cb], set: [model.temporal.enabled=true], reference: ipm_cb}
  - {name: ipm_cb-stream, config: [models/ipm_cb], set: [train.stream_order=true], reference: ipm_cb}
  - {name: ipm_cb-memory-residual, config: [models/ipm_cb], set: [model.temporal.enabled=true, model.temporal.residual=true], reference: ipm_cb}
  - {name: ipm_cb-memory-split, config: [models/ipm_cb], set: [model.temporal.enabled=true, model.temporal.seq_split=5], reference: ipm_cb}
  - {name: ipm_cb-memory-residual-split, config: [models/ipm_cb], set: [model.temporal.enabled=true, model.temporal.residual=true, model.temporal.seq_split=5], reference: ipm_cb}
  - {name: ipm_cb-stream-split, config: [models/ipm_cb], set: [train.stream_order=true, model.temporal.seq_split=5], reference: ipm_cb}
  - {name: bimapper-wide, config: [models/bimapper, wide-range]}
  - {name: bimapper-wide-memory, config: [models/bimapper, wide-range], set: [model.temporal.enabled=true, model.temporal.seq_split=5], reference: bimapper-wide}
  - {name: ipm_cb-wide, config: [models/ipm_cb, wide-range]}
  - {name: ipm_cb-wide-memory, config: [models/ipm_cb, wide-range], set: [model.temporal.enabled=true, model.temporal.seq_split=5], reference: ipm_cb-wide}
  - {name: ipm_cb-memory-tuned, config: [models/ipm_cb], set: [model.temporal.enabled=true, model.temporal.seq_split=5, train.init_from=variant:ipm_cb, 'train.freeze=[gv]'], reference: ipm_cb}
  - {name: ipm_cb-wide-memory-tuned, config: [models/ipm_cb, wide-range], set: [model.temporal.enabled=true, model.temporal.seq_split=5, train.init_from=variant:ipm_cb-wide, 'train.freeze=[gv]'], reference: ipm_cb-wide}
  - {name: ipm_cb-wide-tuned, config: [models/ipm_cb, wide-range], set: [train.init_from=variant:ipm_cb-wide, 'train.freeze=[gv]'], reference: ipm_cb-wide}
  - {name: ipm_cb-tuned, config: [models/ipm_cb], set: [train.init_from=variant:ipm_cb, 'train.freeze=[gv]'], reference: ipm_cb}
