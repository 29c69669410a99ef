"""Topic names of the recording, the same in every profile and on the live view."""

CAMERA = "/camera"
CALIBRATION = "/camera/calibration"
PERCEPTION = "/perception"
STATE = "/state"
MOTION = "/command/motion"
WHEEL = "/command/wheel"
ODOMETRY = "/odometry"
ODOMETRY_DISTANCE = "/odometry/distance"  # ros2 profile only: nav_msgs/Odometry has no odometer
TF = "/tf"
TRAJECTORY = "/trajectory"
LIDAR = "/lidar"
MAP = "/map"
SCENE = "/scene"
EVENTS = "/supervisor/events"
LOG = "/log"

#: sent once (the map) or rarely (the scene): a live client that subscribes late gets the last one
LATCHED = frozenset({MAP, SCENE})
