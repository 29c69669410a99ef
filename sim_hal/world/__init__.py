"""The simulated world: ROS maps extruded into PyBullet, the robot, props, target, renders."""

from sim_hal.world.engine import CameraImage, RenderBackendError
from sim_hal.world.occupancy import MapError, OccupancyMap, load_map
from sim_hal.world.places import Place
from sim_hal.world.robot import Contact, Motion
from sim_hal.world.scene import Body
from sim_hal.world.world import World

__all__ = [
    "Body",
    "CameraImage",
    "Contact",
    "MapError",
    "Motion",
    "OccupancyMap",
    "Place",
    "RenderBackendError",
    "World",
    "load_map",
]
