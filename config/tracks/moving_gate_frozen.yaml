# config/tracks/moving_gate.yaml with ring B frozen at its centre: the reference lap of the
# moving-gate planner must-show (racer plan config/problems/moving_gate_frozen_global.yaml).
name: moving_gate_frozen
quadrotor: ../quadrotors/racer.yaml
camera: ../cameras/d435_640x480.yaml
start: {position: [0.0, 0.0, 1.5], velocity: [0.0, 0.0, 0.0]}
finish: {position: [27.0, 3.0, 1.5]}
gates:
  - {id: A, shape: ring, radius: 1.0, thickness: 0.1, center: [8.0, 0.0, 2.0], yaw_deg: 5,
     prior_uncertainty: 2.0}
  - {id: B, shape: ring, radius: 1.0, thickness: 0.1, center: [18.0, 2.0, 2.0], yaw_deg: 10,
     prior_uncertainty: 2.0}
sequence: [A, B]
obstacles: []
