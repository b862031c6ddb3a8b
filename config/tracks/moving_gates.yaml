# Planner benchmark for moving gates: 30 m, 5 ring gates, three of them moving (back and forth,
# sinusoid, circle), no obstacles, exact priors. `moving_gates_frozen.yaml` is the same track
# with every gate at its centre (the reference lap of the moving-gate must-show):
#   racer plan config/problems/moving_gates_global.yaml
#   racer plan config/problems/moving_gates_frozen_global.yaml
name: moving_gates
quadrotor: ../quadrotors/racer.yaml
camera: ../cameras/d435_640x480.yaml
start: {position: [0.0, 0.0, 1.5], velocity: [0.0, 0.0, 0.0]}
gates:
  - {id: G1, shape: ring, radius: 1.0, thickness: 0.1, center: [6.0, 2.0, 1.5], yaw_deg: 0}
  # Slides across the route at 2 m/s between +-1.5 m.
  - {id: G2, shape: ring, radius: 1.0, thickness: 0.1, center: [12.0, -2.0, 2.0], yaw_deg: 0,
     motion: {type: back_and_forth, axis: [0.0, 1.0, 0.0], amplitude: 1.5, speed: 2.0, phase: 0.0}}
  # Swings up and down: 0.8 m amplitude, 3 s period.
  - {id: G3, shape: ring, radius: 1.0, thickness: 0.1, center: [18.0, 0.0, 2.2], yaw_deg: 0,
     motion: {type: sinusoid, axis: [0.0, 0.0, 1.0], amplitude: 0.8, period: 3.0, phase: 0.0}}
  # Circles in its own plane: 1 m radius, 4 s period.
  - {id: G4, shape: ring, radius: 1.0, thickness: 0.1, center: [24.0, 2.0, 2.5], yaw_deg: 0,
     motion: {type: circle, axis: [1.0, 0.0, 0.0], amplitude: 1.0, period: 4.0, phase: 0.0}}
  - {id: G5, shape: ring, radius: 1.0, thickness: 0.1, center: [30.0, -1.0, 1.5], yaw_deg: 0}
sequence: [G1, G2, G3, G4, G5]
obstacles: []
