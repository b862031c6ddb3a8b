# The default track's global reference as `racer simulate` plans it (planner_flight.yaml's
# speed_max 9 m/s and floor_height 0.5 m) with jerk continuity at the gates: lambda_j = 20 per
# (m/s^3)^2 of jerk jump keeps the body-rate jump at every gate below 0.3 rad/s (0 = off: up
# to 10 rad/s). Moving gates are planned where their motion puts them.
track: ../tracks/default.yaml
quadrotor: ../quadrotors/racer.yaml
planner:
  horizon: all
  speed_max: 9.0
  floor_height: 0.5
  jerk_continuity_weight: 20.0
start:
  time: 0.0
  next_gate: 0
