# split_s_global.yaml (rho 1e7, floor weight 1e8, 97.5 % limit margin) with jerk continuity at
# the gates: lambda_j = 20 per (m/s^3)^2 of jerk jump drives the body-rate jump at every gate
# below 0.3 rad/s (0 = off: up to 13.7 rad/s) and keeps the lap at 18.19 s inside the limits.
# lambda_j = 15-40 all end there; 5, 10 and 50 end in another basin (thrust near zero in the
# half loop, body rate 250-290 rad/s between constraint points), which validation rejects.
track: ../tracks/split_s.yaml
quadrotor: ../quadrotors/split_s_quadrotor.yaml
planner:
  horizon: all
  floor_height: 0.3   # the split-S half loop would otherwise dip below the ground
  floor_weight: 1.0e8
  time_weight: 1.0e7
  limit_margin: 0.975
  jerk_continuity_weight: 20.0
start:
  time: 0.0
  next_gate: 0
