# Named spots of the bundled AWS small warehouse map (rover-fw's own file, not upstream's).
# World frame of map.yaml, metres; yaw_deg CCW from +x. World.place_target("target"),
# World.resolve("start"); the world starts the robot at "start" when it exists.
places:
  start: {x: 0.0, y: -1.0, yaw_deg: 90.0}     # open floor east of the middle blocks, facing north
  target: {x: -5.8, y: 1.0}                   # a bay on the west wall, between two wall stubs
  north_bay: {x: -5.8, y: 5.5}                # the next bay north
  south_corner: {x: -5.5, y: -8.5}            # the south-west corner
  aisle: {x: 3.6, y: -3.0}                    # between the first two rack rows
  east_aisle: {x: 5.6, y: -3.0}               # between the second rack row and the east wall
  south_blocks: {x: -3.4, y: -8.3}            # west of the two southern blocks, out of sight from start (make demo)
