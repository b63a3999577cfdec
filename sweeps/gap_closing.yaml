# A sweep of the gap-closing acceleration at the default settings, 4 seeds each, at full paper scale:
# 12 trainings of about 12 minutes on one CPU each. Run: python -m trafficsmooth.sweep sweeps/gap_closing.yaml
name: gap_closing_sweep
description: the AV wrapper's forced acceleration at h_max, paper 1.5 m/s2, authors' code 1.0
grid:
  gap_closing_accel: [0.5, 1.0, 1.5]
seeds: [0, 1, 2, 3]
evaluation:
  n_vehicles: 200
  n_steps: null
