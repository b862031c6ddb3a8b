# Racing quadrotor of the default closed-loop track (config/tracks/default.yaml), sized like
# the paper's competition drone (Wang et al., §V-B): 1 kg, collective thrust up to 29 N
# (thrust-to-weight 2.96 <= 3), body rates up to 10 rad/s, rotor drag on (the published drag
# model of Wang et al. 2022, as config/quadrotors/racer.yaml: dh, dv in kg/s, cp in s/m).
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
