# Short track for the moving-gate must-show: a static ring A, then ring B moving back and forth
# across the route at 2 m/s (+-1.5 m), then the finish. Both priors are off by up to 2 m.
#   racer simulate config/tracks/moving_gate.yaml --seeds 1..20
name: moving_gate
quadrotor: ../quadrotors/racer.yaml
camera: ../cameras/d435_640x480.yaml
start: {position: [0.0, 0.0, 1.5], velocity: [0.0, 0.0, 0.0]}
finish: {position: [27.0, 3.0, 1.5]}
gates:
  - {id: A, shape: ring, radius: 1.0, thickness: 0.1, center: [8.0, 0.0, 2.0], yaw_deg: 5,
     prior_uncertainty: 2.0}
  - {id: B, shape: ring, radius: 1.0, thickness: 0.1, center: [18.0, 2.0, 2.0], yaw_deg: 10,
     prior_uncertainty: 2.0,
     motion: {type: back_and_forth, axis: [0.0, 1.0, 0.0], amplitude: 1.5, speed: 2.0, phase: 0.0}}
sequence: [A, B]
obstacles: []
