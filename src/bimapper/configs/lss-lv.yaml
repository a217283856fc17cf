# Paper Table 9: LSS in the GV slot with Bi-Mapper's LV stream, ASL and AML fused in, at the
# paper size on the synthetic world (compare with `lss`, the same view transform alone).
base: synthetic.yaml
name: lss-lv
model:
  name: bimapper
  gv: {kind: lss}
