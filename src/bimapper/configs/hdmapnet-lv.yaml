# Paper Table 9: HDMapNet's view transformer in the GV slot with Bi-Mapper's LV stream, ASL and AML fused in, at the
# paper size on the synthetic world (compare with `hdmapnet`, the same view transform alone).
base: synthetic.yaml
name: hdmapnet-lv
model:
  name: bimapper
  gv: {kind: hdmapnet}
