# Fuzz seed: a plan from rest through the first three Split-S gates (the whole-track problems
# of config/problems take minutes in the instrumented build).
track: ../tracks/split_s.yaml
quadrotor: ../quadrotors/split_s_quadrotor.yaml
planner:
  horizon: 3
  gate_constraint: opening
  gate_margin: 0.4
start:
  time: 0.0
  next_gate: 0
