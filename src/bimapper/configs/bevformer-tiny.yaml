# Paper Table 1 baseline, the demo's CPU budget: BEVFormer, single frame (Li et al., ECCV 2022, no temporal self-attention): BEV queries, deformable spatial cross-attention.
# The demo's data, schedule and loss weights (synthetic-demo), so rows compare with `bimapper demo`.
base: synthetic-demo.yaml
name: bevformer-tiny
model:
  name: bevformer
  aml: {mode: off}  # one stream: no mutual learning
