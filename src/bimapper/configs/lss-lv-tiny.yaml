# Paper Table 9 in the demo's CPU budget: LSS + Bi-Mapper's LV stream, ASL and AML
# (compare with `lss-tiny`).
base: synthetic-demo.yaml
name: lss-lv-tiny
model:
  name: bimapper
  gv: {kind: lss}
