# Issue 16's calibration shift: every Table-1 model, trained on the nominal (nuScenes-like) rig, then
# scored on held-out towns rendered with rigs training never saw, the correct calibration given.
# The rigs are bimapper.robustness.rigs.HELD_OUT_RIGS plus the paper's 4-camera robot, each changing
# one factor of the nominal rig (docs/ROBUSTNESS.md, "The rig suite"):
#   taller+0.4m, lower-0.3m        every camera 0.4 m higher (an SUV / van) / 0.3 m lower (a low car)
#   pitch-down-4, pitch-up-3       every camera tilted 4 deg further down / 3 deg up
#   side-yaw+10                    the four side cameras turned 10 deg towards their side (yaw spacing)
#   wide-fov, narrow-fov           focal lengths x 0.8 / x 1.25 (same image size)
#   shifted                        cameras 0.8 m further forward and 0.15 m further out
#   other-vehicle                  a taller vehicle: +0.5 m, 3 deg down, side cameras +8 deg, focal
#                                  x 0.85, 0.5 m forward (the issue's "other vehicle")
#   robot-4cam                     4 level cameras at 1.0 m, fed into the 6 slots by nearest yaw
# Trainings are shared with table1 (same config hash and seed): a finished table1 run folder is only
# scored; a record copied from table1 without robustness rows is not enough, so it is scored too.
#   bimapper experiment run experiments/calibration-shift.yaml && bimapper experiment report experiments/calibration-shift.yaml
name: calibration-shift
description: "Table-1 models on held-out rigs (drop from the nominal rig), demo budget."
base: synthetic-demo
seeds: [0, 1, 2]
reference: bimapper
split: val
robustness: {suites: [rigs], limit: 40}
variants:
  - {name: ipm_cb, config: [models/ipm_cb]}
  - {name: vpn, config: [models/vpn]}
  - {name: lss, config: [models/lss]}
  - {name: hdmapnet, config: [models/hdmapnet]}
  - {name: bevformer, config: [models/bevformer]}
  - {name: gv_only, config: [models/gv_only]}
  - {name: lv_only, config: [models/lv_only]}
  - {name: bimapper, config: [models/bimapper]}
