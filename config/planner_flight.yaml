# Overrides of planner.yaml for flying with perception (racer simulate, record, replay, live):
# keys of planner.yaml, applied on top of it.
#  - speed_max 9 m/s: a gate first seen at the camera's range (<= 10 m) leaves time to correct
#    a prior error of up to 2 m;
#  - floor_height 0.5 m: plans are penalised below it and rejected by validation more than
#    floor_tolerance below it (replans dived below 0.15 m after low gates without it).
# The known-gates ablation drops the speed bound (nothing has to be seen in time).
speed_max: 9.0
floor_height: 0.5
global:
  speed_max: 9.0
  floor_height: 0.5
