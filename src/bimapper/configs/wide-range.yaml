# The wide-range BEV (issue 36's range; StreamMapNet's 100 x 50 m): layer it over any recipe, e.g.
#   bimapper train --config synthetic-demo --config wide-range
# The grid is 100 m along x (forward / back) by 50 m across, at 0.25 m (400 x 200 cells), so the line
# width stays the paper's 0.75 m (3 px); IoU by distance band adds 30-50 m; the view transforms
# that have their own range reach it too (LSS's depth bins to 60 m, HDMapNet's camera-frame map to
# 50 m ahead and 25 m to each side). The paper's 60 x 30 m stays the default.
name: wide-range
grid:
  xbound: [-50.0, 50.0, 0.25]
  ybound: [-25.0, 25.0, 0.25]
gt:
  line_width: 3
model:
  gv:
    lss: {dbound: [4.0, 60.0, 1.0]}
    hdmapnet: {x_bound: [-25.0, 25.0], z_bound: [0.0, 50.0]}
