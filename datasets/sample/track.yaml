# Ground-truth track of this dataset (copy of sample.yaml)
name: sample
start:
  position: [0.0, 0.0, 1.5]
  velocity: [0.0, 0.0, 0.0]
finish:
  position: [27.0, 10.0, 1.5]
gates:
  - {id: S1, shape: ring, radius: 1.0, thickness: 0.1, center: [8.0, 0.0, 2.0], yaw_deg: 5, prior_uncertainty: 1.0}
  - {id: S2, shape: ring, radius: 1.0, thickness: 0.1, center: [16.0, 2.5, 2.2], yaw_deg: 25, prior_uncertainty: 1.0, motion: {type: sinusoid, axis: [0.0, 0.0, 1.0], amplitude: 0.5, period: 4.0, phase: 0.0}}
  - {id: S3, shape: ring, radius: 1.0, thickness: 0.1, center: [22.5, 7.0, 2.0], yaw_deg: 45, prior_uncertainty: 1.0}
sequence: [S1, S2, S3]
obstacles:
  - {id: P1, shape: ellipsoid, center: [12.0, -2.5, 1.5], semi_axes: [0.4, 0.4, 1.5], rpy_deg: [0, 0, 0]}
