# Fuzz seed: a local replan through the next two gates of the moving-gate track.
track: ../tracks/moving_gate.yaml
quadrotor: ../quadrotors/racer.yaml
planner:
  horizon: 2
start:
  position: [0.0, 0.0, 1.5]
  velocity: [3.0, 0.0, 0.0]
  time: 1.0
  next_gate: 0
