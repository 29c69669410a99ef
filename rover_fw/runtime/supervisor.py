"""The safety supervisor: the only path from a decision to ``EscBus.send``.

It runs on its own thread at ``pipeline.control_rate_hz``, independent of the
pipeline. Each tick it reads the devices once (LiDAR scan, FC link and attitude,
ESC telemetry, odometry pose), runs every failsafe on that one observation, and
sends either the newest decided command (capped) or zero throttle. A halt acts in
the tick that sees its cause: the scan read at the start of a tick gates the
command sent at its end. The supervisor times itself on its clock: a tick more than
two periods late holds (``tick_timing``), and the corridor's reach counts the
measured interval since the previous tick, not the nominal period.

Input: :meth:`Supervisor.submit` takes a :class:`~hal.types.MotionCommand` (the
normal path: converted here with :class:`~hal.kinematics.Drive` and
the uniform throttle cap) or a :class:`~hal.types.WheelCommand` (teleop, raw
tests: capped uniformly here). Either way the checks see the body motion the
*capped wheel throttles* produce (forward kinematics), so the kill-switch judges
exactly what would be sent, as in the paper ("monitors the motion commands sent to
the wheels"). ``docs/safety.md`` lists every trip, its reason and its resume rule.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from hal.interfaces import Clock, DeviceHealth, EscBus, FlightController, Lidar
from hal.kinematics import Drive
from hal.types import LaserScan, MotionCommand, Pose, WheelCommand
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.failsafes import (
    BodyMotion,
    CommandWatchdog,
    CorridorGeometry,
    DistanceLimit,
    EscErrors,
    EscTelemetryLoss,
    EStop,
    Failsafe,
    FcLink,
    Finding,
    LidarHealth,
    LidarProximity,
    Observation,
    OdometryHealth,
    ScanView,
    ScanViewer,
    TickTiming,
)
from rover_fw.runtime.failsafes.base import all_finite
from rover_fw.runtime.trips import EventKind, ResetOutcome, SupervisorEvent, Trip, TripBook

log = logging.getLogger(__name__)

EventSink = Callable[[SupervisorEvent], None]
OutputSink = Callable[[WheelCommand], None]


@dataclass(frozen=True)
class SupervisorStatus:
    """A consistent snapshot for the state machine, the ground station and teleop."""

    time: float
    halted: bool
    reasons: tuple[str, ...]  # "check: reason" of every active trip
    trips: tuple[Trip, ...]
    proximity_halt_s: float  # how long the LiDAR proximity halt has held (0 when not)
    mission_failed: str | None
    estop: bool
    nearest_obstacle_m: float | None
    last_output: WheelCommand
    counters: dict[str, int]
    forward_range_m: float | None = None  # closest return in the footprint's band straight ahead


@dataclass(frozen=True)
class _Intake:
    wheel: WheelCommand
    motion: BodyMotion
    received_at: float


class Supervisor:
    """Owns the ESC bus; see the module docstring. Thread-safe."""

    def __init__(
        self,
        config: RoverConfig,
        esc: EscBus,
        clock: Clock,
        *,
        lidar: Lidar | None,
        fc: FlightController | None,
        odometry: Callable[[], Pose | None] | None,
        on_event: EventSink | None = None,
        on_output: OutputSink | None = None,
        on_scan: Callable[[LaserScan], None] | None = None,
        history: int = 1000,
    ) -> None:
        sup = config.supervisor
        if lidar is None and sup.require_lidar:
            raise ValueError(
                "no LiDAR given but supervisor.require_lidar is true: "
                "the kill-switch is mandatory unless explicitly disabled"
            )
        self.config = config
        self._esc = esc
        self._clock = clock
        self._lidar = lidar
        self._fc = fc
        self._odometry = odometry
        self._on_event = on_event
        self._on_output = on_output
        self._on_scan = on_scan
        self._last_scan: LaserScan | None = None
        self.period = 1.0 / config.pipeline.control_rate_hz
        self.cap = config.limits.throttle_cap
        self.drive = Drive(config.geometry)
        self.health = DeviceHealth()
        # the footprint's width: what lies in it straight ahead is the forward range
        self._band = config.geometry.robot_radius_m + sup.corridor_margin_m

        self._estop = EStop()
        checks: list[Failsafe] = [self._estop, TickTiming()]
        if lidar is not None:
            geometry = CorridorGeometry(
                radius=config.geometry.robot_radius_m + sup.corridor_margin_m,
                halt_distance=sup.halt_distance_m,
                brake_decel=sup.brake_decel_m_s2,
                spin_radius=max(config.geometry.robot_radius_m - sup.spin_tolerance_m, 0.0),
            )
            checks += [LidarHealth(sup.lidar_timeout_s), LidarProximity(geometry)]
        checks.append(CommandWatchdog(sup.command_timeout_s))
        if fc is not None:
            checks.append(FcLink(sup.fc_timeout_s))
        checks += [EscTelemetryLoss(sup.esc_timeout_s), EscErrors()]
        if odometry is not None:
            checks += [OdometryHealth(), DistanceLimit(config.limits.distance_limit_m)]
        self.checks: dict[str, Failsafe] = {c.name: c for c in checks}

        self._viewer = ScanViewer(
            self.health,
            mount_yaw_rad=float(np.deg2rad(config.lidar.mount_yaw_deg)),
            min_range=config.lidar.min_range_m,
            max_range=config.lidar.max_range_m,
            min_valid_fraction=sup.lidar_min_valid_fraction,
        )
        self._book = TripBook(sup.resume_clear_s)
        self._lock = threading.RLock()
        self._intake: _Intake | None = None
        self._command_error: str | None = None
        self._last_obs: Observation | None = None
        self._last_output = WheelCommand.stop(clock.now())
        self._last_tick: float | None = None
        self._mission_failed: str | None = None
        self._events: deque[SupervisorEvent] = deque(maxlen=history)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -- input -------------------------------------------------------------------
    def submit(self, command: MotionCommand | WheelCommand) -> bool:
        """Hand over the newest decision; ``False`` (counted, holds) when it is malformed."""
        now = self._clock.now()
        try:
            wheel = self._to_wheels(command)
            motion = self._body_motion(wheel)
        except (TypeError, ValueError, ArithmeticError) as exc:
            message = f"{type(command).__name__}: {exc}"
            self.health.error("command_invalid", message)
            with self._lock:
                self._intake = None
                self._command_error = message
            return False
        with self._lock:
            self._intake = _Intake(wheel, motion, now)
            self._command_error = None
        return True

    def _to_wheels(self, command: object) -> WheelCommand:
        if isinstance(command, MotionCommand):
            if not all_finite(command.vx, command.vy, command.yaw_rate):
                raise ValueError(
                    f"non-finite velocity vx={command.vx!r} vy={command.vy!r} "
                    f"yaw_rate={command.yaw_rate!r}"
                )
            raw = self.drive.kinematics.to_wheels(command.vx, command.vy, command.yaw_rate)
            if float(np.max(np.abs(raw))) / self.drive.max_rim_speed > self.cap:
                self.health.count("capped")
            return self.drive.wheel_command(command, self.cap)
        if isinstance(command, WheelCommand):
            # rebuild so a duck-typed or mutated object is validated again
            throttle = tuple(float(t) for t in command.throttle)
            checked = WheelCommand(throttle, command.stamp, command.source_stamp)  # type: ignore[arg-type]
            peak = max(abs(t) for t in checked.throttle)
            if peak <= self.cap:
                return checked
            self.health.count("capped")
            scale = self.cap / peak
            scaled = tuple(t * scale for t in checked.throttle)
            return WheelCommand(scaled, checked.stamp, checked.source_stamp)  # type: ignore[arg-type]
        raise TypeError("expected a MotionCommand or a WheelCommand")

    def _body_motion(self, wheel: WheelCommand) -> BodyMotion:
        return BodyMotion(*self.drive.body_from_throttle(wheel.throttle))

    # -- one control period ------------------------------------------------------
    def tick(self) -> WheelCommand:
        """Read the devices, run every check, send the result; returns what was sent."""
        now = self._clock.now()
        reads = self._read_devices(now)
        events: list[SupervisorEvent] = []
        with self._lock:
            try:
                obs = replace(self._with_command(reads), interval=self._interval(now))
                self._last_obs = obs
                events = self._evaluate(obs)
                out = self._output(now)
            except Exception as exc:  # never let a bug in here move the rover or stop the loop
                self.health.error("internal_error", f"{type(exc).__name__}: {exc}")
                log.exception("supervisor tick failed; holding")
                out = WheelCommand.stop(now)
            self._send(out)
        self._dispatch(events, out)
        self._dispatch_scan(reads)
        return out

    def _interval(self, now: float) -> float | None:
        """Time since the previous tick on the supervisor's clock; ``None`` for the first."""
        last = self._last_tick
        self._last_tick = now if last is None else max(last, now)  # an e-stop tick may race
        return None if last is None else max(now - last, 0.0)

    def _dispatch_scan(self, reads: Observation) -> None:
        """Hand each new scan once to ``on_scan`` (the recorder), after the command went out."""
        scan = reads.scan.scan if reads.scan is not None else None
        if scan is None or scan is self._last_scan or self._on_scan is None:
            return
        self._last_scan = scan
        try:
            self._on_scan(scan)
        except Exception as exc:
            self.health.error("scan_sink_error", f"{type(exc).__name__}: {exc}")

    def _read_devices(self, now: float) -> Observation:
        """Every device read once, each guarded: a read that raises is an input, not a crash."""
        errors: dict[str, str] = {}

        def guarded(source: str, fn: Callable[[], Any]) -> Any:
            try:
                return fn()
            except Exception as exc:  # a device fault is an input, not a crash
                errors[source] = f"{type(exc).__name__}: {exc}"
                self.health.error(f"{source}_read_error", errors[source])
                return None

        scan_view: ScanView | None = None
        if self._lidar is not None:
            scan = guarded("lidar", self._lidar.scan)
            if scan is not None:
                scan_view = guarded("lidar", lambda: self._viewer.view(scan))
        link_ok = attitude = pose = None
        if self._fc is not None:
            link_ok = bool(guarded("fc", self._fc.link_ok))
            attitude = guarded("fc", self._fc.attitude)
        telemetry = guarded("esc", lambda: tuple(self._esc.telemetry()))
        if self._odometry is not None:
            pose = guarded("odometry", self._odometry)
        return Observation(
            now=now,
            period=self.period,
            lidar_present=self._lidar is not None,
            scan=scan_view,
            link_ok=link_ok,
            attitude=attitude,
            telemetry=telemetry,
            pose=pose,
            errors=errors,
        )

    def _with_command(self, obs: Observation) -> Observation:
        """Add the newest decision (held under the lock) to the device read-outs."""
        intake = self._intake
        errors = dict(obs.errors)
        if self._command_error is not None:
            errors["command"] = self._command_error
        return replace(
            obs,
            command=intake.wheel if intake else None,
            motion=intake.motion if intake else BodyMotion(),
            command_received_at=intake.received_at if intake else None,
            errors=errors,
        )

    def _run_check(self, check: Failsafe, obs: Observation) -> Finding | None:
        try:
            return check.check(obs)
        except Exception as exc:  # a failing check holds: fail safe, counted
            self.health.error("check_error", f"{check.name}: {type(exc).__name__}: {exc}")
            return Finding(f"check failed: {type(exc).__name__}: {exc}")

    def _evaluate(self, obs: Observation) -> list[SupervisorEvent]:
        events: list[SupervisorEvent] = []
        for check in self.checks.values():
            finding = self._run_check(check, obs)
            event = self._book.update(obs.now, check.name, check.rule, finding)
            if event is not None:
                events.append(event)
                if event.details.get("mission_failed") and self._mission_failed is None:
                    self._mission_failed = event.reason
        self._events.extend(events)
        return events

    def _output(self, now: float) -> WheelCommand:
        intake = self._intake
        if self._book.active() or intake is None:
            return WheelCommand.stop(now)
        throttle = intake.wheel.throttle
        if max(abs(t) for t in throttle) > self.cap + 1e-12:  # unreachable by construction
            self.health.error("cap_guard", f"throttle {throttle} above cap {self.cap}")
            return WheelCommand.stop(now)
        return WheelCommand(throttle, stamp=now, source_stamp=intake.wheel.source_stamp)

    def _send(self, out: WheelCommand) -> None:
        try:
            self._esc.send(out)
        except Exception as exc:  # the ESCs' own timeout stops the wheels if sends fail
            self.health.error("send_error", f"{type(exc).__name__}: {exc}")
        self._last_output = out

    def _dispatch(self, events: list[SupervisorEvent], out: WheelCommand) -> None:
        for event in events:
            log.log(
                logging.WARNING if event.kind is EventKind.TRIP else logging.INFO,
                "supervisor %s %s: %s",
                event.kind,
                event.check,
                event.reason,
            )
            if self._on_event is not None:
                try:
                    self._on_event(event)
                except Exception as exc:
                    self.health.error("event_sink_error", f"{type(exc).__name__}: {exc}")
        if self._on_output is not None:
            try:
                self._on_output(out)
            except Exception as exc:
                self.health.error("output_sink_error", f"{type(exc).__name__}: {exc}")

    # -- operator actions ----------------------------------------------------------
    def estop(self, source: str, reason: str = "") -> WheelCommand:
        """Latch an emergency stop (teleop, GCS) and act on it now, not at the next tick."""
        with self._lock:
            self._estop.engage(source, reason, self._clock.now())
        return self.tick()

    def reset(self, checks: Iterable[str] | None = None, by: str = "operator") -> ResetOutcome:
        """Clear latched trips (all, or the named ones) whose cause is gone; e-stop included.

        A trip whose cause persists stays, and its refusal is an event too.
        """
        names = None if checks is None else list(checks)
        unknown = [n for n in names or () if n not in self.checks]
        if unknown:
            raise ValueError(f"unknown checks {unknown}; known: {sorted(self.checks)}")
        reads = self._read_devices(self._clock.now())  # judge the cause on the devices now
        with self._lock:
            now = reads.now
            obs = self._with_command(reads)

            def recheck(name: str) -> Finding | None:
                check = self.checks[name]
                check.reset(obs)
                return self._run_check(check, obs)

            outcome, events = self._book.reset(now, names, recheck, by)
            self._events.extend(events)
        self._dispatch(events, self._last_output)
        return outcome

    # -- read-outs ---------------------------------------------------------------
    @property
    def halted(self) -> bool:
        with self._lock:
            return bool(self._book.active())

    @property
    def reasons(self) -> tuple[str, ...]:
        with self._lock:
            return tuple(f"{t.check}: {t.reason}" for t in self._book.active())

    def active_trips(self) -> tuple[Trip, ...]:
        with self._lock:
            return self._book.active()

    @property
    def proximity_halted(self) -> bool:
        with self._lock:
            return self._book.get(LidarProximity.name) is not None

    def proximity_halt_s(self) -> float:
        """Seconds the LiDAR proximity halt has held without a break (trap detection)."""
        with self._lock:
            trip = self._book.get(LidarProximity.name)
            return 0.0 if trip is None else max(self._clock.now() - trip.since, 0.0)

    @property
    def mission_failed(self) -> str | None:
        """The distance-limit reason once the mission has failed, else ``None``."""
        with self._lock:
            return self._mission_failed

    @property
    def last_output(self) -> WheelCommand:
        with self._lock:
            return self._last_output

    def events(self) -> list[SupervisorEvent]:
        """Every trip, resume and reset so far (the newest ``history`` of them)."""
        with self._lock:
            return list(self._events)

    def forward_range(self) -> float | None:
        """Closest return straight ahead in the footprint's band (target lock's range)."""
        with self._lock:
            view = self._last_obs.scan if self._last_obs is not None else None
            return view.range_ahead(self._band) if view is not None else None

    def status(self) -> SupervisorStatus:
        with self._lock:
            obs = self._last_obs
            view = obs.scan if obs is not None else None
            nearest = view.nearest if view is not None else None
            ahead = self.forward_range()
            trips = self._book.active()
            return SupervisorStatus(
                time=self._clock.now(),
                halted=bool(trips),
                reasons=tuple(f"{t.check}: {t.reason}" for t in trips),
                trips=trips,
                proximity_halt_s=self.proximity_halt_s(),
                mission_failed=self._mission_failed,
                estop=self._estop.engaged,
                nearest_obstacle_m=nearest,
                last_output=self._last_output,
                counters=self.health.snapshot(),
                forward_range_m=ahead,
            )

    # -- running on its own thread -----------------------------------------------
    def start(self) -> None:
        if self._thread is not None:
            raise RuntimeError("supervisor already started")
        self._stop.clear()
        with self._lock:
            self._last_tick = None  # time before the loop runs is not lateness
        self._thread = threading.Thread(target=self._run, name="supervisor", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        next_at = self._clock.now()
        while not self._stop.is_set():
            self.tick()
            next_at += self.period
            delay = next_at - self._clock.now()
            if delay < -self.period:  # fell behind by more than a period: don't burst
                self.health.count("overrun")
                next_at = self._clock.now()
                delay = 0.0
            self._clock.sleep(max(delay, 0.0))

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the loop and leave the wheels at zero throttle."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                log.warning("supervisor thread did not stop within %.1f s", timeout)
            self._thread = None
        with self._lock:
            self._send(WheelCommand.stop(self._clock.now()))

    def __enter__(self) -> Supervisor:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
