# Intel RealSense D435-like depth stream at 640x480: ~87 deg horizontal field of view
# (fx = 320 / tan(43.5 deg) = 337.2 px), depth in millimetres (16-bit PNG), 0.3-10 m.
# T_body_camera maps OpenCV camera axes (x right, y down, z forward) into the body frame
# (x forward, y left, z up): body x = camera z, body y = -camera x, body z = -camera y; the
# camera sits 8 cm ahead of and 2 cm above the body origin.
width: 640
height: 480
fx: 337.2
fy: 337.2
cx: 319.5
cy: 239.5
depth_scale: 1000
min_range: 0.3
max_range: 10.0
T_body_camera:
  - [0.0,  0.0, 1.0, 0.08]
  - [-1.0, 0.0, 0.0, 0.0]
  - [0.0, -1.0, 0.0, 0.02]
  - [0.0,  0.0, 0.0, 1.0]
