# The tiny CPU model preset (bimapper/config/presets.py): 6 cameras at 64 x 192, C = 32,
# BEV 96 x 192 over 60 x 30 m. The starting point for CPU demos and tests.
base: preset:tiny-cpu
