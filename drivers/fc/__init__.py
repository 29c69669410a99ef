"""Flight controller over MAVLink 2: heading, yaw rate and IMU with link supervision."""
