# Global plan through every gate of the Split-S benchmark from rest (Foehn et al. 2021).
# Tuned for this track (the planner's defaults are unchanged): rho = 1e7 (global default 1e6)
# trades more of the penalty margin for time; the ground-clearance weight 1e8 (default 1e6)
# keeps the half loop above floor_height - floor_tolerance, which the heavier time weight
# would otherwise pull it below; planning against 97.5 % of the limits (default 97 %) leaves
# the result inside the true limits (max 27.32 / 27.52 N, 14.93 / 15 rad/s). Lap 18.18 s
# (defaults: 18.39 s, at 15.19 / 15 rad/s, inside the 3 % validation tolerance only).
track: ../tracks/split_s.yaml
quadrotor: ../quadrotors/split_s_quadrotor.yaml
planner:
  horizon: all
  floor_height: 0.3   # the split-S half loop would otherwise dip below the ground
  floor_weight: 1.0e8
  time_weight: 1.0e7
  limit_margin: 0.975
start:
  time: 0.0
  next_gate: 0
