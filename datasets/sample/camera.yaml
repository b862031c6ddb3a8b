# Depth camera of this dataset (docs/ARCHITECTURE.md camera file): intrinsics in px, depth_scale in PNG units per metre, ranges in m, T_body_camera maps camera-frame points into the body
width: 640
height: 480
fx: 337.19999999999999
fy: 337.19999999999999
cx: 319.5
cy: 239.5
depth_scale: 1000
min_range: 0.29999999999999999
max_range: 10
T_body_camera:
  - [0, 0, 1, 0.080000000000000002]
  - [-1, 0, 0, 0]
  - [0, -1, 0, 0.02]
  - [0, 0, 0, 1]
