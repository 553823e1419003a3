# The operator's pace parameters, fitted by `comanip calibrate` to the paper's
# Table I times (their ranges and sources: comanip/config/calibration.yaml).
# Use it with `comanip experiment --config FILE`.
calibration:
  command: comanip calibrate --cells no_obstacle --out /tmp/fit_ow.yaml --jobs 2
  date: '2026-12-24'
  seed: 0
  cells:
  - no_obstacle
  reps: 2
  evaluations: 13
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
      time_s: 64.8
      paper_s: 64.7
      ratio: 1.002
    wrist/no_obstacle:
      time_s: 33.3
      paper_s: 33.6
      ratio: 0.991
    hybrid/no_obstacle:
      time_s: 31.58
      paper_s: 36.2
      ratio: 0.873
    compliance/no_obstacle:
      time_s: 24.58
      paper_s: 25.3
      ratio: 0.971
operator:
  decision_s: 2.183
  wrist_speed_mps: 0.03
  reposition_s: 1.5
  pull_speed_mps: 0.055
