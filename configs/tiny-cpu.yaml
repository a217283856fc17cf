# The tiny CPU model preset (bimapper/config/presets.py): 6 cameras at 64 x 192, C = 32,
# RegNetX-400MF trunks (timm regnetx_004), BEV 80 x 160 over 60 x 30 m (0.375 m).
# The starting point for CPU demos and tests.
base: preset:tiny-cpu
