"""Decision layer: from perception scores and odometry to motion commands."""
