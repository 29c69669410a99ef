# Source (SRC) and destination (DST) points for `rover-fw eval` on the Nav2 depot map
# (../shared/data/maps/nav2_bringup/depot.yaml: ros-navigation/navigation2,
# nav2_bringup/maps/depot.{pgm,yaml} at a3a97043, Apache-2.0; see ../shared/data/PROVENANCE.md).
# The map has no places file; these five points were chosen by us (rover-fw) on that map,
# in RoboSim2D's manifest format (name -> [x, y] in map metres; every SRC[a] -> DST[b] with
# a != b is a pair, 20 here). Each is at least 0.65 m from the nearest wall or unknown cell
# (robot radius 0.22-0.25 m plus a 0.4 m margin). Only NW and SW see each other in a
# straight line (the west wall); AISLE lies between the two shelf rows, SE behind them, NE
# north of the east shelf, and the NW -> NE line meets the tilted crate. docs/eval.md,
# "Depot results".
SRC:
  NW   : [ 1.00, 12.20]
  SW   : [ 1.00,  3.50]
  NE   : [28.80, 12.00]
  SE   : [28.80,  1.00]
  AISLE: [25.30,  4.40]

DST:
  NW   : [ 1.00, 12.20]
  SW   : [ 1.00,  3.50]
  NE   : [28.80, 12.00]
  SE   : [28.80,  1.00]
  AISLE: [25.30,  4.40]
