# Default closed-loop track of `racer simulate`, modelled on the 2022 DJI RoboMaster autonomous
# racing event of the paper (Wang et al., §V-B): about 160 m (161 m of straight lines between
# the start, the gates and the finish), 11 ring gates of 1 m radius, three of them moving
# (back_and_forth at 2 m/s, sinusoid, circle), one narrow rectangular slot that must be crossed
# banked (an `attitude` gate, paper §IV-B.2), two moving ellipsoid obstacles crossing the
# route, and a prior map that is off by up to 2 m per gate (`prior_uncertainty`).
#
# Optional keys read by `racer simulate` (not part of the architecture document's track format; paths are
# relative to this file): `quadrotor` (quadrotor file) and `camera` (depth camera file).
name: default
quadrotor: ../quadrotors/racer.yaml
camera: ../cameras/d435_640x480.yaml
start:
  position: [0.0, 0.0, 1.5]
  velocity: [0.0, 0.0, 0.0]
finish:
  position: [26.4, -9.6, 1.5]
gates:
  - {id: G1, shape: ring, radius: 1.0, thickness: 0.1, center: [9.6, 0.0, 2.0], yaw_deg: 9,
     prior_uncertainty: 2.0}
  # Moves across the route at 2 m/s between +-1.5 m (paper Fig. 1: a sliding gate).
  - {id: G2, shape: ring, radius: 1.0, thickness: 0.1, center: [21.6, 3.6, 2.2], yaw_deg: 22,
     prior_uncertainty: 2.0,
     motion: {type: back_and_forth, axis: [-0.37, 0.93, 0.0], amplitude: 1.5, speed: 2.0, phase: 0.0}}
  - {id: G3, shape: ring, radius: 1.0, thickness: 0.1, center: [33.6, 9.6, 2.5], yaw_deg: 43,
     prior_uncertainty: 2.0}
  # Swings up and down: 0.8 m amplitude, 4 s period.
  - {id: G4, shape: ring, radius: 1.0, thickness: 0.1, center: [40.8, 21.6, 2.4], yaw_deg: 84,
     prior_uncertainty: 2.0,
     motion: {type: sinusoid, axis: [0.0, 0.0, 1.0], amplitude: 0.8, period: 4.0, phase: 0.0}}
  - {id: G5, shape: ring, radius: 1.0, thickness: 0.1, center: [36.0, 33.6, 2.2], yaw_deg: 131,
     prior_uncertainty: 2.0}
  # Narrow slot (0.7 m wide, 1.8 m high): the planner banks the drone by about 35 degrees
  # while crossing (wanted body z-axis z_des, tolerance theta_tol of paper Eq. (gap)).
  - {id: GAP, shape: rectangle, size: [0.7, 1.8], thickness: 0.1, center: [26.4, 38.4, 2.2],
     yaw_deg: 171, prior_uncertainty: 2.0,
     attitude: {z_des: [0.09, 0.57, 0.82], tolerance: 0.1}}
  - {id: G6, shape: ring, radius: 1.0, thickness: 0.1, center: [14.4, 37.2, 2.5], yaw_deg: -159,
     prior_uncertainty: 2.0}
  # Circles in its own plane: 0.7 m radius, 5 s period.
  - {id: G7, shape: ring, radius: 1.0, thickness: 0.1, center: [4.8, 30.0, 2.4], yaw_deg: -127,
     prior_uncertainty: 2.0,
     motion: {type: circle, axis: [-0.60, -0.80, 0.0], amplitude: 0.7, period: 5.0, phase: 0.0}}
  - {id: G8, shape: ring, radius: 1.0, thickness: 0.1, center: [0.0, 18.0, 2.0], yaw_deg: -109,
     prior_uncertainty: 2.0}
  - {id: G9, shape: ring, radius: 1.0, thickness: 0.1, center: [-3.6, 6.0, 2.5], yaw_deg: -84,
     prior_uncertainty: 2.0}
  - {id: G10, shape: ring, radius: 1.0, thickness: 0.1, center: [2.4, -6.0, 2.0], yaw_deg: -43,
     prior_uncertainty: 2.0}
  - {id: G11, shape: ring, radius: 1.0, thickness: 0.1, center: [14.4, -10.8, 2.2], yaw_deg: -9,
     prior_uncertainty: 2.0}
sequence: [G1, G2, G3, G4, G5, GAP, G6, G7, G8, G9, G10, G11]
obstacles:
  # Crosses the G1 -> G2 leg sideways at 1.5 m/s, +-3 m.
  - {id: O1, shape: ellipsoid, center: [15.6, 1.8, 2.1], semi_axes: [0.4, 0.4, 0.8],
     rpy_deg: [0, 0, 0],
     motion: {type: back_and_forth, axis: [0.0, 1.0, 0.0], amplitude: 3.0, speed: 1.5, phase: 0.0}}
  # Crosses the G7 -> G8 leg: sinusoid along x, 2.5 m amplitude, 5 s period.
  - {id: O2, shape: ellipsoid, center: [2.4, 24.0, 2.2], semi_axes: [0.5, 0.5, 0.6],
     rpy_deg: [0, 0, 0],
     motion: {type: sinusoid, axis: [1.0, 0.0, 0.0], amplitude: 2.5, period: 5.0, phase: 1.0}}
