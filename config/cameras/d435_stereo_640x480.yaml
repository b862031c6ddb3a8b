# Intel RealSense D435-like depth stream at 640x480 with its stereo error model switched on:
# same intrinsics, range and mounting as d435_640x480.yaml. Depth is triangulated from a
# disparity d = fx b / z (b = 50 mm baseline), so an RMS matching error of 0.07 px gives
# sigma(z) = 0.07 z^2 / (337.2 * 0.05) = 0.0042 z^2 m (4 mm at 1 m, 10 cm at 5 m). The renderer
# adds spatially correlated disparity noise (matching-window blobs), 1/32 px disparity
# quantisation, blob-shaped holes and flying pixels at depth edges.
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
stereo:
  baseline: 0.05              # m
  subpixel: 0.07              # px RMS disparity error (noise_k: 0 = derive k from this)
  correlation_px: 4           # px, correlated noise blob size
  correlated_share: 0.7       # share of the noise variance that is correlated
  disparity_step: 0.03125     # px, 5-bit subpixel disparity
  hole_fraction: 0.03         # share of pixels lost in holes
  hole_size_px: 5             # px
  flying_pixel_fraction: 0.5  # share of depth-edge pixels with a mixed depth
  edge_jump: 0.15             # m (+ 5 % of z), depth step that counts as an edge
