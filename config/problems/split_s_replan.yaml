# A local replan through the next two Split-S gates from a moving state.
track: ../tracks/split_s.yaml
quadrotor: ../quadrotors/split_s_quadrotor.yaml
planner:
  horizon: 2
start:
  position: [-1.1, -1.6, 3.6]
  velocity: [8.0, 0.0, 0.0]
  acceleration: [0.0, 0.0, 0.0]
  time: 2.0
  next_gate: 1
