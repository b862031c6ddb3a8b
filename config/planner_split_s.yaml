# Local replans for the Split-S closed loop with known gates (`racer simulate
# config/tracks/split_s.yaml --known-gates --planner config/planner_split_s.yaml`), on top of
# planner.yaml. Split-S gates are 0.6-1.2 s apart and two of them are stacked (G4 over G5,
# opposite headings): with 2 gates ahead a plan ends at G5, 0.8 m above the ground, diving at
# 7.5 m/s with nothing feasible after it. 4 gates ahead see the pull-up; rho = 1e5 (paper 1e4)
# flies closer to the global reference (apps/RESULTS.md §4).
# No speed bound (planner_flight.yaml's 9 m/s is for gates that must be seen in time; here the
# gates are known).
horizon: 4
time_weight: 1.0e5
speed_max: 0.0
global:
  time_weight: 1.0e6   # keep planner.yaml's global reference
  speed_max: 0.0
