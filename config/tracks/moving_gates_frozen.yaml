# config/tracks/moving_gates.yaml with every gate frozen at its centre: the reference lap of
# the moving-gate planner must-show (racer plan config/problems/moving_gates_frozen_global.yaml).
name: moving_gates_frozen
quadrotor: ../quadrotors/racer.yaml
camera: ../cameras/d435_640x480.yaml
start: {position: [0.0, 0.0, 1.5], velocity: [0.0, 0.0, 0.0]}
gates:
  - {id: G1, shape: ring, radius: 1.0, thickness: 0.1, center: [6.0, 2.0, 1.5], yaw_deg: 0}
  - {id: G2, shape: ring, radius: 1.0, thickness: 0.1, center: [12.0, -2.0, 2.0], yaw_deg: 0}
  - {id: G3, shape: ring, radius: 1.0, thickness: 0.1, center: [18.0, 0.0, 2.2], yaw_deg: 0}
  - {id: G4, shape: ring, radius: 1.0, thickness: 0.1, center: [24.0, 2.0, 2.5], yaw_deg: 0}
  - {id: G5, shape: ring, radius: 1.0, thickness: 0.1, center: [30.0, -1.0, 1.5], yaw_deg: 0}
sequence: [G1, G2, G3, G4, G5]
obstacles: []
