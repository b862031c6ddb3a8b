# Global plan through every gate of the Split-S benchmark from rest (Foehn et al. 2021).
track: ../tracks/split_s.yaml
quadrotor: ../quadrotors/split_s_quadrotor.yaml
planner:
  horizon: all
  floor_height: 0.3   # the split-S half loop would otherwise dip below the ground
start:
  time: 0.0
  next_gate: 0
