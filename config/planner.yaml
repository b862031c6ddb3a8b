# Racing planner defaults. `racer plan` problems override any key under `planner:`.
# These are exactly the C++ defaults of ReplannerOptions / RacingOptions (and
# RacingOptions::globalDefaults() for `global:`); a unit test checks that they agree.
# Local replans use the top level (paper competition setting: N = 2 gates ahead, M = 4 pieces,
# lambda_t = lambda_b = 100, lambda_g = lambda_d = 1e4); `horizon: all` plans one trajectory
# through every gate of the track (the global reference) with the `global:` overrides.
horizon: 2                 # gates ahead, or "all"
gate_constraint: hard      # hard (centres) | soft | opening (anywhere in the opening)
gate_margin: 0.4           # m kept from the frame in opening mode
pieces_per_segment: 4      # M
samples_per_piece: 8       # constraint points per piece
time_weight: 1.0e4         # rho, cost per second
soft_gate_weight: 1.0e4    # lambda_gate (soft variant), 1/m^2
thrust_weight: 100.0       # lambda_t
body_rate_weight: 100.0    # lambda_b
gap_weight: 1.0e6          # lambda_g (G is O(1): keep lambda / rho = 100)
obstacle_weight: 1.0e6     # lambda_d (likewise)
gap_sample_range: 4        # n_ran
obstacle_margin: 0.3       # m added to obstacle semi-axes
obstacle_clearance: 0.0    # m, validation rejects plans nearer than this to an obstacle surface
speed_max: 0.0             # m/s, 0 = no speed limit
floor_height: off          # m, lowest allowed altitude (ground clearance), or off
floor_weight: 1.0e6        # lambda_z
floor_tolerance: 0.2       # m, validation rejects plans dipping more below floor_height
floor_lowest: off          # m, a low start or gate target lowers the floor at most to here, or off
limit_margin: 0.97         # plan against 97% of thrust/body-rate limits (flights: 0.93)
initial_speed: 6.0         # m/s, initial time allocation
initial_speed_factors: [1.0]  # multi-start factors on initial_speed (no warm start)
min_segment_time: 0.05     # s, shortest segment of the initial guess
max_iterations: 40         # L-BFGS iterations (warm-started replans; flights: 200)
function_tolerance: 1.0e-5   # relative cost change that ends a local replan
gradient_tolerance: 1.0e-7
validation_samples_per_piece: 50
limit_tolerance: 0.03      # validated overshoot allowed
gate_tolerance: 1.0e-6     # m, hard gates / openings must be met to this
jerk_continuity_weight: 0.0  # lambda_j per (m/s^3)^2 of jerk jump at gates; 0 = off (paper)
earliest_crossing_weight: 1.0e7  # lambda_e per s^3 before a gate's earliest crossing (unidentified moving gates)
penalty_escalations: 0     # re-solves with stiffer penalties when the result breaks a limit or the floor; 0 = off
penalty_escalation_factor: 10.0  # weight factor per re-solve (constraint points per piece doubled)
max_detour_factor: 3.0     # not usable: path > 3x straight line or time > 3x its bound; 0 = off
free_tail: true            # optimise the end velocity and acceleration
yaw_free_body_rate: true   # bound the tilt rate; the heading cancels omega_z
crossing_time_search: true # moving gates: DP over crossing times before the solve (skipped if all static)
crossing_candidates: 24    # candidate crossing times per gate and window
crossing_window: 1.5       # s, each gate's candidate window after its reachability bound
crossing_seeds: 1          # searched seeds solved without warm start (best kept)
topologies: true           # local replans: also try paths around obstacles
topology_offset: 0.5       # m
topology_min_gain: 0.0     # fraction a path around an obstacle must beat a usable direct one by
rescue_escalations: 0      # no usable candidate: re-solve one with stiffer penalties, flown only if the plan in flight is unsafe
threads: 2                 # parallel candidate optimisations (topologies), 1..64
evaluation_threads: 1      # threads sharing one cost evaluation (segments split; same results for any count), 1..64
global:
  pieces_per_segment: 3
  samples_per_piece: 12
  limit_margin: 0.97
  time_weight: 1.0e6
  initial_speed: 10.0
  max_iterations: 1000
  function_tolerance: 1.0e-10
  crossing_seeds: 3
  evaluation_threads: 2

