# Racing quadrotor of the default closed-loop track (config/tracks/default.yaml), sized like
# the paper's competition drone (Wang et al., §V-B): 1 kg, collective thrust up to 29 N
# (thrust-to-weight 2.96 <= 3), body rates up to 10 rad/s, rotor drag on (the published drag
# model of Wang et al. 2022: force -R diag(dh, dh, dv) R^T (1 + cp |v|) v, dh and dv in kg/s,
# cp in s/m). Converted from the earlier per-unit-mass form (dh 0.2 1/s, dv 0.1 1/s, cp 0.01 1/m
# isotropic quadratic): the rotor-plane drag dh (1 + cp |v|) |v| is unchanged at every speed
# (3.0 N at 10 m/s, 5.25 N at 15 m/s); the drag along the body z-axis is within 5 % of the old
# one over 10-15 m/s (2.1 vs 2.0 N at 10 m/s, 2.84 vs 2.81 N at 12.5, 3.68 vs 3.75 N at 15).
name: racer
mass: 1.0
gravity: 9.81
thrust_min: 0.5          # collective, N
thrust_max: 29.0         # collective, N (thrust-to-weight 2.96)
body_rate_max: 10.0      # rad/s
drag: {dh: 0.2, dv: 0.14, cp: 0.05}   # kg/s, kg/s, s/m
inertia: [0.0025, 0.0025, 0.0045]   # kg m^2 (simulator only)
arm_length: 0.15                    # m; the simulator's collision sphere radius
motor_time_constant: 0.02           # s
