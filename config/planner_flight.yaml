# Overrides of planner.yaml for flying with perception (racer simulate, record, replay, live):
# keys of planner.yaml, applied on top of it.
#  - speed_max 9 m/s: a gate first seen at the camera's range (<= 10 m) leaves time to correct
#    a prior error of up to 2 m;
#  - floor_height 0.5 m: plans are penalised below it and rejected by validation more than
#    floor_tolerance below it (replans dived below 0.15 m after low gates without it).
#  - floor_lowest 0.35 m: a gate of the prior map lower than the floor lowers it only to here,
#    the arbiter's min_height (0.15 m) + floor_tolerance, so replans validation accepts are
#    not all refused by the arbiter (fault soak seed 37);
#  - limit_margin 0.93 and max_iterations 200: the local settings the closed-loop results were
#    measured with (planner.yaml's 0.97 / 40 are tuned for replans along a reference flown at
#    the limits); top-level keys also reach `global:`, so it restates its own.
#  - obstacle_clearance 0.15 m: a plan validation accepts stays a drone radius (the arm length
#    of config/quadrotors/racer.yaml) from every predicted obstacle surface; with 0 plans
#    passing 0.05-0.14 m from it were flown into obstacles whose prediction was 0.1 m off.
#  - rescue_escalations 2: a replan whose candidates all break a limit or the floor is solved
#    again with stiffer penalties, and that plan flies when the plan in flight is no longer
#    safe. Late corrections of a moving gate's estimate (G4, G7 under dropped frames and
#    latency) otherwise left every replan of the last second rejected and the stale plan flew
#    into the frame. Session 18, default mode: default track 195 / 200 instead of 191 / 200,
#    fault soak 154 + 29 safe stops with 13 collisions instead of 142 + 26 with 26.
# The known-gates ablation drops the speed bound (nothing has to be seen in time).
speed_max: 9.0
obstacle_clearance: 0.15
floor_height: 0.5
floor_lowest: 0.35
limit_margin: 0.93
max_iterations: 200
rescue_escalations: 2
global:
  speed_max: 9.0
  floor_height: 0.5
  floor_lowest: 0.35
  limit_margin: 0.97
  max_iterations: 1000
