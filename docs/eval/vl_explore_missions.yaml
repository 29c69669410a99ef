# Rover config for the VL-Explore rows of docs/eval.md (rover-fw eval --config): the
# defaults, with each mission stopped at 300 s of mission time instead of 900 s, so a
# sweep that fails a pair does not spend a quarter of an hour on it (a mission that has
# not found the bear in 300 s has driven 50-80 m on the paper's scene). Success still
# means the bear within 1 m before limits.distance_limit_m (100 m).
limits:
  time_limit_s: 300
