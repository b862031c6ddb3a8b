# Global plan through every gate of the Split-S benchmark from rest, crossing anywhere inside
# each 2.4 m square opening with 0.4 m kept from the frame (1.6 m x 1.6 m usable).
track: ../tracks/split_s.yaml
quadrotor: ../quadrotors/split_s_quadrotor.yaml
planner:
  horizon: all
  floor_height: 0.3   # the split-S half loop would otherwise dip below the ground
  gate_constraint: opening
  gate_margin: 0.4
  max_iterations: 3000  # crossing points add freedom; 1000 stops at 17.30 s
start:
  time: 0.0
  next_gate: 0
