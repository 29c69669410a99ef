# Rover config of the "straight ahead and blank walls" trial (docs/decision.md, docs/eval.md):
# docs/eval/vl_explore_missions.yaml (each mission stopped at 300 s) with the forward
# speed held by what lies straight ahead and plain tile columns read as walls. Both are
# off by default: on the paper's scene they halved the kill-switch halts (2.36 against
# 4.71 per 10 m, 33 finds of 60 against 35), on the depot they did not (7/12 against
# 9/12, 2.76 against 3.02).
limits:
  time_limit_s: 300
mixer:
  ahead_min_navigability: -0.9
target_lock:
  ahead_min_navigability: -0.9
blank_walls:
  column_std: 10.0
