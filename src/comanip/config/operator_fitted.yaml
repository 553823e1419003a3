# Placeholder values, to be replaced by `comanip calibrate`.
operator:
  decision_s: 1.2
  wrist_speed_mps: 0.1
  reposition_s: 3.0
  pull_speed_mps: 0.12
