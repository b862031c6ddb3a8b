# Global plan through every gate of config/tracks/moving_gates_frozen.yaml from rest.
track: ../tracks/moving_gates_frozen.yaml
quadrotor: ../quadrotors/racer.yaml
planner:
  horizon: all
start:
  time: 0.0
  next_gate: 0
