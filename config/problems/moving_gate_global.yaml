# Global plan through every gate of config/tracks/moving_gate.yaml from rest.
track: ../tracks/moving_gate.yaml
quadrotor: ../quadrotors/racer.yaml
planner:
  horizon: all
start:
  time: 0.0
  next_gate: 0
