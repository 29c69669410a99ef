"""The kill-switch against the simulated world, in lockstep: contact scenarios without threads.

The real :class:`~rover_fw.runtime.supervisor.Supervisor` owns the wheels of a rover
in a :class:`~sim_hal.world.World` through the lockstep rig's in-process devices (motor
model, LiDAR revolutions delivered one period old, FC samples). Each control period
the scenario's command is submitted and the supervisor ticks; the world steps in
between. Odometry is the world's true pose, so a scenario isolates the kill-switch.
Contacts are grouped and classified as the mission report does
(:mod:`rover_fw.runtime.contacts`). Imported on its own: it needs PyBullet.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from hal.types import MotionCommand, Pose
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.contacts import ContactEpisode, ContactLog, ControlView
from rover_fw.runtime.report import PROXIMITY_CHECK
from rover_fw.runtime.supervisor import Supervisor
from rover_fw.runtime.trips import EventKind
from sim_hal.clock import SimClock
from sim_hal.direct.esc import DirectEscBus
from sim_hal.direct.fc import DirectFlightController
from sim_hal.direct.lidar import DirectLidar
from sim_hal.world.loop import SimLoop
from sim_hal.world.world import World

#: a scenario's driver: mission time and the rover's true pose -> the command to submit
Driver = Callable[[float, Pose], MotionCommand]
#: the devices' first samples arrive and the start-up holds clear within this
SETTLE_S = 0.8


class KillSwitchRig:
    """A supervisor driving the simulated rover; :meth:`run` counts what it touched."""

    def __init__(self, world: World, config: RoverConfig | None = None) -> None:
        self.config = config or RoverConfig()
        self.world = world
        self.clock = SimClock(world.time)
        self.esc = DirectEscBus(self.config, seed=self.config.sim.seed, now=world.time)
        self.fc = DirectFlightController(
            world.heading_sample, rate_hz=self.config.fc.attitude_rate_hz, now=world.time
        )
        self.lidar = DirectLidar(world.raycast, self.config.lidar, now=world.time)
        self.loop = SimLoop(world, self.clock, motor_rpm=self.esc.motor_rpm)
        for device in (self.esc, self.fc, self.lidar):
            self.loop.add_hook(device.tick)
        self.supervisor = Supervisor(
            self.config,
            self.esc,
            self.clock,
            lidar=self.lidar,
            fc=self.fc,
            odometry=world.robot_pose,
        )
        self.log = ContactLog(world)
        self._period = 1.0 / self.config.pipeline.control_rate_hz

    def run(self, seconds: float, driver: Driver) -> int:
        """Drive for ``seconds`` of simulated time; returns the contacts it made."""
        before = self.world.contact_count
        end = self.clock.now() + seconds
        next_tick = self.clock.now()
        while self.clock.now() < end:
            if self.clock.now() + 1e-9 >= next_tick:
                command = driver(self.clock.now(), self.world.robot_pose())
                self.supervisor.submit(command)
                sent = self.supervisor.tick()
                status = self.supervisor.status()
                self.log.tick(
                    ControlView(
                        status.time,
                        (command.vx, command.vy, command.yaw_rate),
                        self.supervisor.drive.body_from_throttle(sent.throttle),
                        status.halted,
                        status.reasons,
                        status.nearest_obstacle_m,
                        self.world.robot_pose().yaw,
                    )
                )
                next_tick += self._period
            self.loop.step()
        return self.world.contact_count - before

    def drive(self, command: MotionCommand, seconds: float) -> int:
        """Settle, then drive as the mission's halted state does: zero while the supervisor
        halts, ``command`` again once it resumes. Returns the contacts made."""
        self.run(SETTLE_S, lambda _t, _p: MotionCommand())
        supervisor = self.supervisor
        return self.run(seconds, lambda _t, _p: MotionCommand() if supervisor.halted else command)

    @property
    def halts(self) -> int:
        """LiDAR kill-switch halts so far."""
        events = self.supervisor.events()
        return sum(1 for e in events if e.kind is EventKind.TRIP and e.check == PROXIMITY_CHECK)

    def episodes(self) -> list[ContactEpisode]:
        return self.log.episodes(started_at=0.0)


def on_turn(speed: float, yaw_rate: float, turned_deg: float, inset: float) -> tuple[float, float]:
    """A point ``inset`` inside the circle a forward turn from the origin (heading +x) drives."""
    rho = speed / yaw_rate
    phi = math.radians(turned_deg)
    return (rho - inset) * math.sin(phi), rho - (rho - inset) * math.cos(phi)
