# split_s_global.yaml with jerk continuity at the gates: lambda_j = 20 per (m/s^3)^2 of jerk
# jump drives the body-rate jump at every gate below 0.3 rad/s (0 = off: up to 13.7 rad/s).
# The jump term pulls the half loop lower, so the ground-clearance weight is raised to keep it
# above floor_height - floor_tolerance.
track: ../tracks/split_s.yaml
quadrotor: ../quadrotors/split_s_quadrotor.yaml
planner:
  horizon: all
  floor_height: 0.3
  floor_weight: 1.0e7
  jerk_continuity_weight: 20.0
start:
  time: 0.0
  next_gate: 0
