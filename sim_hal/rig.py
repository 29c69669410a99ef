"""The simulated rover: every device on the far side of its real wire, around one World.

The firmware runs unchanged against it: its config's device strings are rewritten
(:meth:`SimRig.device_strings`) to point at the rig (``dronecan:virtual:CH``,
``mavlink:udpout:127.0.0.1:PORT``, ``lds2d:LD06:/dev/pts/N``, ``sim:front``, clock
``sim``), and the real drivers
talk to a simulated ESC node on the CAN bus, a MAVLink vehicle on loopback UDP
and a LiDAR writing its serial protocol into a pty. Only the camera is a HAL
device, rendering the world directly.
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from drivers.esc.can_link import bus_opener
from sim_hal.clock import SimClock
from sim_hal.esc.dronecan_node import SimDroneCanEscNode
from sim_hal.esc.node import SimEscNode, SimEscParams, rover_motor_rpm
from sim_hal.esc.vesc_node import SimVescNode
from sim_hal.fc.vehicle import SimFlightController
from sim_hal.lidar.emitter import PtyLidar
from sim_hal.settings import SimSettings
from sim_hal.world.loop import SimLoop
from sim_hal.world.world import World

log = logging.getLogger(__name__)


def place_start_and_target(
    world: World, start: Sequence[float] | str | None, target_at: Sequence[float] | str | None
) -> None:
    """Put the robot at ``start`` (a place name or x, y[, yaw]) and the bear at ``target_at``."""
    if start is not None:
        place = world.resolve(start)
        world.set_robot_pose(place.x, place.y, place.yaw or 0.0)
    if target_at is not None:
        world.place_target(target_at)


class SimRig:
    """World, clock, loop and the simulated devices of one mission."""

    def __init__(
        self,
        config: SimSettings,
        map_path: str | Path,
        *,
        start: Sequence[float] | str | None = None,
        target_at: Sequence[float] | str | None = "target",
    ) -> None:
        self.config = config
        self.world = World.from_map(map_path, config)
        self._opened: list[Any] = [self.world]
        try:
            self._build(start, target_at)
        except BaseException:
            self.close()
            raise

    def _build(
        self, start: Sequence[float] | str | None, target_at: Sequence[float] | str | None
    ) -> None:
        config, world = self.config, self.world
        place_start_and_target(world, start, target_at)
        self.clock = SimClock(stall_timeout_s=config.sim.clock_stall_timeout_s)
        self.esc_scheme = config.devices.esc.split(":", 1)[0]
        self.can_channel = f"rover-sim-{uuid.uuid4().hex[:8]}"
        params = SimEscParams.from_config(config, seed=config.sim.seed)
        opener = bus_opener("virtual", self.can_channel)
        self.esc: SimEscNode = (
            SimVescNode(opener, params, self.clock, pole_pairs=config.esc.vesc_pole_pairs)
            if self.esc_scheme == "vesc"
            else SimDroneCanEscNode(opener, params, self.clock)
        )
        self._opened.append(self.esc)
        self.esc.start()
        self.loop = SimLoop(
            world, self.clock, motor_rpm=lambda: rover_motor_rpm(self.esc, config.esc)
        )
        self.fc = SimFlightController(
            world.heading_sample,
            link="udpin",
            port=0,
            clock=self.clock,
            system_id=config.fc.system_id,
        )
        self._opened.append(self.fc)
        self.lidar = PtyLidar("LD06", world.raycast, clock=self.clock, seed=config.sim.seed)
        self._opened.append(self.lidar)

    # -- what the firmware connects to -----------------------------------------------------
    def device_strings(self) -> dict[str, str]:
        """The ``devices`` section that points the firmware's real drivers at this rig."""
        return {
            "esc": f"{self.esc_scheme}:virtual:{self.can_channel}",
            "fc": f"mavlink:udpout:127.0.0.1:{self.fc.port}",
            "camera": "sim:front",
            "lidar": f"lds2d:LD06:{self.lidar.port}",
            "clock": "sim",
        }

    def device_context(self) -> dict[str, Any]:
        """What the registry passes to the backends: the sim clock, and the world and loop
        the ``sim:`` camera renders from inside the loop's step."""
        return {"clock": self.clock, "world": self.world, "loop": self.loop}

    def truth(self) -> tuple[float, float, float]:
        pose = self.world.robot_pose()
        return pose.x, pose.y, pose.yaw

    # -- lifetime --------------------------------------------------------------------------
    def start(self) -> None:
        self.loop.start()

    def close(self) -> None:
        loop = getattr(self, "loop", None)
        if loop is not None:
            loop.stop()
        for device in reversed(self._opened):
            try:
                device.close()
            except Exception:
                log.exception("closing sim %s failed", type(device).__name__)
        self._opened.clear()
