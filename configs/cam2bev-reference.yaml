# cam2bev-paper on the released code's grid (preset cam2bev-reference): the whole label, 200 x 400
# cells of 0.1765 x 0.2212 m. For comparison with the paper's 86.7 only: not the Cam2BEV protocol.
base: [cam2bev-paper.yaml, preset:cam2bev-reference]
name: cam2bev-reference
