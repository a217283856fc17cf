# cam2bev-paper on the released code's Cam2BEV evaluation grid: the whole 604 x 964 label
# (70.6 x 44.2 m) squashed to 200 x 400 cells (0.1765 m along x, 0.2212 m along y). Not the Cam2BEV
# protocol; for comparison with the paper's 86.7 only (docs/cam2bev.md).
base: cam2bev-paper.yaml
name: cam2bev-reference
grid:
  xbound: [-35.30732, 35.30732, 0.17653660]
  ybound: [-22.12201, 22.12201, 0.2212201]
