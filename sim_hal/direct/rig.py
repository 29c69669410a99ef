"""The lockstep rover: world, clock, loop and in-process devices, stepped by one caller.

No thread and no wire: :meth:`LockstepRig.step` moves the world by one
``sim.time_step_s`` from the motors' rpm, advances the clock and ticks the ESC motors,
FC, LiDAR and camera in that order; the firmware's lockstep driver
(``rover_fw.runtime.lockstep``) runs its control tick, supervisor tick and perception
between steps. The same seed, map, pair and settings therefore give the same mission.
Device strings ``sim`` (ESC, FC, LiDAR), ``sim:front`` (camera) and ``sim`` (clock) name
the rig's devices; :meth:`device_context` is what the registry needs to find them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sim_hal.clock import SimClock
from sim_hal.direct.esc import DirectEscBus
from sim_hal.direct.fc import DirectFlightController
from sim_hal.direct.lidar import DirectLidar
from sim_hal.rig import place_start_and_target
from sim_hal.settings import SimSettings
from sim_hal.world.loop import SimLoop
from sim_hal.world.world import World


class LockstepRig:
    """One mission's simulated rover for lockstep runs (see the module docstring)."""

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
        try:
            place_start_and_target(self.world, start, target_at)
        except BaseException:
            self.world.close()
            raise
        # Never attached to a loop thread: a sleep would advance it itself, and nothing sleeps.
        self.clock = SimClock(stall_timeout_s=config.sim.clock_stall_timeout_s)
        self.esc = DirectEscBus(config, seed=config.sim.seed)
        self.fc = DirectFlightController(
            self.world.heading_sample, rate_hz=config.fc.attitude_rate_hz
        )
        self.lidar = DirectLidar(self.world.raycast, config.lidar)
        self.loop = SimLoop(self.world, self.clock, motor_rpm=self.esc.motor_rpm)
        for device in (self.esc, self.fc, self.lidar):
            self.loop.add_hook(device.tick)

    def device_strings(self) -> dict[str, str]:
        """The ``devices`` section that names this rig's devices."""
        return {"esc": "sim", "fc": "sim", "lidar": "sim", "camera": "sim:front", "clock": "sim"}

    def device_context(self) -> dict[str, Any]:
        """What the registry passes to the backends: the rig (ESC, FC, LiDAR), and the
        world, clock and loop the ``sim:`` camera renders from (it hooks itself on last)."""
        return {"rig": self, "clock": self.clock, "world": self.world, "loop": self.loop}

    def step(self) -> float:
        """One world step and every device's tick; returns the new simulated time."""
        return self.loop.step()

    def truth(self) -> tuple[float, float, float]:
        pose = self.world.robot_pose()
        return pose.x, pose.y, pose.yaw

    def start(self) -> None:
        """Nothing runs by itself: the caller steps (for the same shape as SimRig)."""

    def close(self) -> None:
        self.world.close()
