# The operator's pace parameters, fitted by `comanip calibrate` to the paper's
# Table I times (their ranges and sources: comanip/config/calibration.yaml).
# Use it with `comanip experiment --config FILE`.
calibration:
  command: comanip calibrate --cells no_obstacle --out /tmp/fit_full.yaml --jobs 2
  date: '2026-12-24'
  seed: 0
  cells:
  - no_obstacle
  reps: 2
  evaluations: 33
  ranges:
    decision_s:
    - 0.6
    - 3.0
    wrist_speed_mps:
    - 0.03
    - 0.3
    reposition_s:
    - 1.5
    - 6.0
    pull_speed_mps:
    - 0.05
    - 0.3
  fitted_cells:
    voice/no_obstacle:
      time_s: 64.63
      paper_s: 64.7
      ratio: 0.999
    wrist/no_obstacle:
      time_s: 33.77
      paper_s: 33.6
      ratio: 1.005
    hybrid/no_obstacle:
      time_s: 35.26
      paper_s: 36.2
      ratio: 0.974
    compliance/no_obstacle:
      time_s: 25.1
      paper_s: 25.3
      ratio: 0.992
operator:
  decision_s: 2.177
  wrist_speed_mps: 0.034
  reposition_s: 5.941
  pull_speed_mps: 0.07
