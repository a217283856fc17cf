# Paper Table 9 in the demo's CPU budget: HDMapNet's view transformer + Bi-Mapper's LV stream, ASL and AML
# (compare with `hdmapnet-tiny`).
base: synthetic-demo.yaml
name: hdmapnet-lv-tiny
model:
  name: bimapper
  gv: {kind: hdmapnet}
