# The east end of the Nav2 depot (../shared/data/maps/nav2_bringup/depot.yaml, Apache-2.0;
# see ../shared/data/PROVENANCE.md): three of the five points of nav2_depot_pairs.yaml,
# the six ordered pairs among them, for VL-Explore missions on a map its settings were not
# tuned on (docs/eval.md, "Depot results"). AISLE lies between the two shelf rows, SE
# behind them, NE north of the east shelf: no pair sees its target from the start.
SRC:
  NE   : [28.80, 12.00]
  SE   : [28.80,  1.00]
  AISLE: [25.30,  4.40]

DST:
  NE   : [28.80, 12.00]
  SE   : [28.80,  1.00]
  AISLE: [25.30,  4.40]
