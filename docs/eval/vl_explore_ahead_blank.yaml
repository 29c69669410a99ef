# Rover config of the "straight ahead and blank walls" trial (docs/decision.md, docs/eval.md):
# docs/eval/vl_explore_missions.yaml (each mission stopped at 300 s) with the forward
# speed held by what lies straight ahead and plain tile columns read as walls. Both are
# off by default: on the paper's scene they more than halved the kill-switch halts and
# found the bear less often.
limits:
  time_limit_s: 300
mixer:
  ahead_min_navigability: -0.9
target_lock:
  ahead_min_navigability: -0.9
blank_walls:
  column_std: 10.0
