"""The firmware: devices, perception pipeline, mission, supervisor, recorder and GCS link.

Threads and who owns what:

- pipeline stages (``rover_fw.runtime.pipeline``): camera -> preprocess -> inference ->
  correlation -> decision. The decision stage runs :meth:`Mission.step` with the new
  perception and submits the command to the supervisor.
- control loop (this module): at ``pipeline.control_rate_hz`` it updates odometry and
  runs :meth:`Mission.step` without a new frame, so turns, timers and limits advance
  between frames.
- supervisor: the only path to the ESC bus, on its own thread (``runtime.supervisor``).

A command is submitted only while the perception it rests on is fresh (captured within
``mixer.stale_perception_s``, the same age at which navigate and target lock stop) or
the operator drives by hand, so a frozen camera or a stalled pipeline starves the
supervisor's watchdog, which holds the wheels. The bound is the capture age, not the
watchdog's ``command_timeout_s``: the decision delay alone (0.35-0.6 s here) would use
up that, and every slow frame would hold the rover.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from hal.perception import Perception
from hal.types import Attitude, Frame, MotionCommand, Pose, WheelCommand
from rover_fw.config.schema import RoverConfig
from rover_fw.odometry import Odometry
from rover_fw.runtime.channels import MapAlignment
from rover_fw.runtime.channels.scene import map_alignment
from rover_fw.runtime.contacts import ContactLog, ContactSource, ControlView
from rover_fw.runtime.devices import DeviceSet
from rover_fw.runtime.gcs.link import GcsCallbacks, GcsLink
from rover_fw.runtime.gcs.modes import GcsMode
from rover_fw.runtime.gcs.snapshot import TelemetrySnapshot
from rover_fw.runtime.pipeline import DelayMeter, Pipeline, Stage
from rover_fw.runtime.pipeline_mode import choose_mode
from rover_fw.runtime.recorder import LogForwarder, Recorder
from rover_fw.runtime.report import (
    ABORTED,
    MapLayer,
    MissionSummary,
    path_length,
    revisit_share,
    write_report,
)
from rover_fw.runtime.sd_notify import SystemdNotifier
from rover_fw.runtime.supervisor import Supervisor
from rover_fw.runtime.trips import SupervisorEvent
from statemachine import Mission
from statemachine.look_around import LookAroundResult
from statemachine.machine import TransitionRecord
from statemachine.table import DONE, FAILED, HALTED, IDLE, MANUAL

log = logging.getLogger(__name__)

TERMINAL = (DONE, FAILED)
TRAJECTORY_PERIOD_S = 0.2


class PerceptionSource(Protocol):
    """Frame -> Perception in the pipeline's three perception stages (CLIP or oracle)."""

    def preprocess(self, frame: Frame) -> Any: ...
    def infer(self, tiles: Any) -> Any: ...
    def correlate(self, embedded: Any) -> Perception: ...
    def reset_mission(self) -> None: ...


@dataclass
class MissionLog:
    """What the firmware keeps in memory for the report (the recording has everything)."""

    started_at: float | None = None
    ended_at: float | None = None
    trajectory: list[tuple[float, float, float, float]] = field(default_factory=list)
    transitions: list[TransitionRecord] = field(default_factory=list)
    look_arounds: list[LookAroundResult] = field(default_factory=list)
    frames: int = 0


class Firmware:
    """One mission's worth of firmware around an opened :class:`DeviceSet`."""

    def __init__(
        self,
        config: RoverConfig,
        devices: DeviceSet,
        perception: PerceptionSource,
        *,
        target: str,
        perception_label: str = "clip",
        recorder: Recorder | None = None,
        gcs: bool = True,
        truth: Callable[[], tuple[float, float, float]] | None = None,
        contacts: ContactSource | None = None,
    ) -> None:
        self.config = config
        self.devices = devices
        self.clock = devices.clock
        self.target = target
        self.perception_label = perception_label
        self.recorder = recorder
        self._perception = perception
        self._truth = truth
        self._contacts = ContactLog(contacts) if contacts is not None else None
        self._submitted: MotionCommand | None = None  # the newest decision the supervisor got
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self.finished = threading.Event()
        self.log = MissionLog()
        self.meter = DelayMeter()
        self.odometry = Odometry.from_config(config)
        self._attitude: Attitude | None = None
        self._pose: Pose | None = None
        self._last_perception: Perception | None = None
        self._fresh_until = -math.inf
        self._last_traj = -math.inf
        self.mission = Mission(
            config, self.clock, listener=self._on_transition, on_look_around=self._on_look_around
        )
        self.supervisor = Supervisor(
            config,
            devices.esc,
            self.clock,
            lidar=devices.lidar,
            fc=devices.fc,
            odometry=lambda: self._pose,
            on_event=self._on_event,
            on_output=self._on_output,
            on_scan=recorder.scan if recorder is not None else None,
        )
        self.pipeline_mode, self.pipeline_mode_reason = choose_mode(config.pipeline, perception)
        log.info("pipeline: %s (%s)", self.pipeline_mode, self.pipeline_mode_reason)
        self.pipeline = Pipeline(
            source=self._read_frame,
            stages=[
                Stage("preprocess", perception.preprocess),
                Stage("inference", perception.infer),
                Stage("correlation", perception.correlate),
                Stage("decision", self._decide),
            ],
            sink=lambda _cmd, _packet: None,
            clock=self.clock,
            mode=self.pipeline_mode,  # type: ignore[arg-type]
        )
        self.gcs: GcsLink | None = None
        if gcs and config.gcs.endpoint is not None:
            self.gcs = GcsLink(
                config.gcs,
                telemetry=self.snapshot,
                callbacks=GcsCallbacks(self._gcs_mode, self._gcs_estop, self._gcs_manual),
                clock=self.clock,
            )
        self._systemd = SystemdNotifier.from_environment()  # READY=1 and WatchdogSec pings
        self._control = threading.Thread(target=self._control_loop, name="control", daemon=True)
        self._log_forwarder = (
            None
            if recorder is None
            else LogForwarder(recorder, self.clock, config.recorder.log_level)
        )

    # -- lifetime ------------------------------------------------------------------------
    def start(self, *, threads: bool = True) -> None:
        """Start the mission (initial look-around) and, unless ``threads`` is false, every
        thread; without them a lockstep driver calls :meth:`control_tick`,
        :meth:`process_frame` and the supervisor's ``tick`` in turn
        (``rover_fw.runtime.lockstep``)."""
        self._perception.reset_mission()
        if self._log_forwarder is not None:
            logging.getLogger().addHandler(self._log_forwarder)
        if threads:
            self.supervisor.start()
            if self.gcs is not None:
                self.gcs.start()
            self._control.start()
            self.pipeline.start()
        with self._lock:
            self.log.started_at = self.clock.now()
            self.mission.start()

    def stop(self) -> None:
        """Stop the threads; the supervisor leaves zero throttle on the bus."""
        self._stop.set()
        self._systemd.stopping()
        self.pipeline.stop()
        if self._control.is_alive():
            self._control.join(timeout=2.0)
        self.supervisor.stop()
        if self.gcs is not None:
            self.gcs.close()
        if self._log_forwarder is not None:
            logging.getLogger().removeHandler(self._log_forwarder)
        self._systemd.close()
        self.log.ended_at = self.clock.now()

    def wait(self, timeout_s: float, progress: Callable[[Firmware], None] | None = None) -> bool:
        """Wait until the mission ends or ``timeout_s`` of wall time pass; True if it ended."""
        deadline = time.monotonic() + timeout_s
        while not self.finished.wait(0.5):
            if progress is not None:
                progress(self)
            if time.monotonic() > deadline:
                return False
        if progress is not None:
            progress(self)
        return True

    # -- the two decision paths ------------------------------------------------------------
    def _read_frame(self, timeout: float) -> Frame | None:
        frame = self.devices.camera.read(timeout)
        if frame is not None:
            self.count_frame(frame)
        return frame

    def count_frame(self, frame: Frame) -> None:
        """A frame came from the camera: counted and recorded before perception sees it."""
        self.log.frames += 1
        if self.recorder is not None:
            self.recorder.frame(frame)

    def _decide(self, perception: Perception) -> MotionCommand:
        """Pipeline stage 4: the mission decides on a new perception."""
        if self.recorder is not None:
            self.recorder.perception(perception)
        with self._lock:
            self._last_perception = perception
            self._fresh_until = perception.stamp + self.config.mixer.stale_perception_s
            return self._step(perception)

    def _control_loop(self) -> None:
        period = 1.0 / self.config.pipeline.control_rate_hz
        while not self._stop.is_set():
            t0 = self.clock.now()
            self.control_tick()
            self.clock.sleep(max(0.0, period - (self.clock.now() - t0)))

    def control_tick(self) -> None:
        """One control period: odometry, then the mission without a new frame."""
        try:
            self._update_odometry(self.clock.now())
            with self._lock:
                self._step(None)
            self._systemd.alive()  # only a tick that ran feeds the service watchdog
        except Exception:  # the loop must outlive any bug in one tick
            log.exception("control tick failed")

    def process_frame(self, frame: Frame) -> MotionCommand | None:
        """The pipeline's four stages on one frame, in the caller's thread (lockstep).

        A stage that raises drops the frame, as a failing stage does in the pipeline.
        """
        source = self._perception
        try:
            return self._decide(source.correlate(source.infer(source.preprocess(frame))))
        except Exception:
            log.exception("frame %d: a pipeline stage failed; frame dropped", frame.seq)
            return None

    def _step(self, perception: Perception | None) -> MotionCommand:
        now = self.clock.now()
        command = self.mission.step(
            perception,
            self._pose,
            self._attitude,
            halted=self.supervisor.halted,
            forward_range=self.supervisor.forward_range(),
            proximity=self.supervisor.proximity_halted,
        )
        if self.mission.state == MANUAL or now <= self._fresh_until:
            self.supervisor.submit(command)
            self._submitted = command
            if self.recorder is not None and perception is not None:
                self.recorder.motion(command)
        if self.mission.state in TERMINAL or self.supervisor.mission_failed:
            self.finished.set()
        return command

    def _update_odometry(self, now: float) -> None:
        self.odometry.update_wheels(self.devices.esc.telemetry())
        attitude = self.devices.fc.attitude()
        if attitude is not None and attitude is not self._attitude:
            self.odometry.update_attitude(attitude)
            self._attitude = attitude
        self._pose = self.odometry.pose()
        if now - self._last_traj >= TRAJECTORY_PERIOD_S:
            self._last_traj = now
            x, y, yaw = (
                self._truth() if self._truth else (self._pose.x, self._pose.y, self._pose.yaw)
            )
            start = self.log.started_at if self.log.started_at is not None else now
            self.log.trajectory.append((now - start, x, y, yaw))
            if self.recorder is not None:
                if self._truth is not None:  # the map frame where the simulation says it is
                    alignment = map_alignment((x, y, yaw), self._pose)
                    self.recorder.record(MapAlignment(self._pose.stamp, *alignment))
                self.recorder.pose(self._pose)

    # -- callbacks -------------------------------------------------------------------------
    def _on_transition(self, record: TransitionRecord) -> None:
        self.log.transitions.append(record)  # the state machine logs it already
        if self.recorder is not None:
            self.recorder.transition(record.source, record.dest, record.trigger, record.reason)
        if self.gcs is not None:
            self.gcs.post_statustext(f"{record.source}->{record.dest}: {record.reason}"[:200])

    def _on_look_around(self, result: LookAroundResult) -> None:
        self.log.look_arounds.append(result)
        if self.recorder is not None:
            self.recorder.record(result)

    def _on_event(self, event: SupervisorEvent) -> None:
        if self.recorder is not None:
            self.recorder.event(event)

    def _on_output(self, command: WheelCommand) -> None:
        self.meter.on_command_sent(command.source_stamp, command.stamp)
        if self.recorder is not None:
            self.recorder.wheel(command)
        if self._contacts is not None:
            self._contacts.tick(self._control_view(command))

    def _control_view(self, sent: WheelCommand) -> ControlView:
        """This tick's command and supervisor view, kept as the context of a contact."""
        status = self.supervisor.status()
        decided = self._submitted
        yaw = self._truth()[2] if self._truth is not None else (self._pose or Pose()).yaw
        return ControlView(
            t=status.time - (self.log.started_at or 0.0),
            command=(0.0, 0.0, 0.0)
            if decided is None
            else (decided.vx, decided.vy, decided.yaw_rate),
            sent=self.supervisor.drive.body_from_throttle(sent.throttle),
            halted=status.halted,
            trips=status.reasons,
            nearest_obstacle_m=status.nearest_obstacle_m,
            yaw=yaw,
        )

    def _gcs_mode(self, mode: GcsMode) -> bool:
        with self._lock:
            state = self.mission.state
            if mode is GcsMode.MANUAL:
                return state == MANUAL or self.mission.manual()
            if mode is GcsMode.HOLD:
                return self.mission.halt("ground station HOLD")
            if state == MANUAL:
                self.mission.release_manual()
            if self.mission.state == HALTED and self.mission.resume():
                return True
            return self.mission.start()

    def _gcs_estop(self) -> None:
        self.supervisor.estop("gcs", "ground station e-stop")
        with self._lock:
            if self.mission.state == MANUAL:
                self.mission.release_manual()
            self.mission.halt("ground station e-stop")

    def _gcs_manual(self, command: MotionCommand) -> None:
        with self._lock:
            self.mission.manual_command(command)

    # -- read-outs -------------------------------------------------------------------------
    def snapshot(self) -> TelemetrySnapshot:
        """The ground station's view, built from the newest samples (cheap, thread-safe)."""
        status = self.supervisor.status()
        esc = self.devices.esc.telemetry()
        health = {
            "fc": self.devices.fc.link_ok(),
            "esc": all(t is not None for t in esc),
            "camera": self._fresh_until >= self.clock.now(),
            "supervisor": not self.supervisor.halted,
        }
        if self.devices.lidar is not None:
            health["lidar"] = "lidar_health" not in self.supervisor.reasons
        if self.recorder is not None:
            stats = self.recorder.stats()
            health["recorder"] = stats.failed is None and not any(stats.dropped.values())
        drivers = {"esc": self.devices.esc, "fc": self.devices.fc, "camera": self.devices.camera}
        if self.devices.lidar is not None:
            drivers["lidar"] = self.devices.lidar
        reasons = self.supervisor.reasons
        return TelemetrySnapshot(
            state=self.mission.state,
            moving=not self.supervisor.halted and self.mission.state not in (IDLE, *TERMINAL),
            attitude=self._attitude,
            pose=self._pose,
            esc=esc,
            wheel_command=self.supervisor.last_output,
            nearest_obstacle_m=status.nearest_obstacle_m,
            perception=self._last_perception,
            health=health,
            halt_reason=", ".join(reasons) if reasons else None,
            rejects={name: device.health.rejected() for name, device in drivers.items()},
        )

    def summary(self) -> MissionSummary:
        """The report's numbers, from what this run measured."""
        state = self.mission.state
        start = self.log.started_at or 0.0
        end = self.log.ended_at if self.log.ended_at is not None else self.clock.now()
        reason = self.mission.outcome or self.supervisor.mission_failed or "stopped"
        outcome = state if state in TERMINAL else ABORTED
        if self.supervisor.mission_failed and outcome != DONE:
            outcome = FAILED
        track = [(x, y) for _, x, y, _ in self.log.trajectory]
        trips = [
            (e.time - start, e.check, e.reason)
            for e in self.supervisor.events()
            if e.kind == "trip"
        ]
        return MissionSummary(
            target=self.target,
            perception_source=self.perception_label,
            outcome=outcome,
            reason=reason,
            duration_s=end - start,
            path_length_m=path_length(track),
            decision_delay_p50_s=self.meter.percentile(50),
            decision_delay_p95_s=self.meter.percentile(95),
            decisions_per_s=self.meter.throughput(),
            frames=self.log.frames,
            trajectory=list(self.log.trajectory),
            transitions=[
                (r.time - start, r.source, r.dest, r.reason) for r in self.log.transitions
            ],
            supervisor_events=trips,
            contacts=self._contacts.count if self._contacts is not None else 0,
            contact_episodes=self._contacts.episodes(start) if self._contacts is not None else [],
            revisit_share=revisit_share(track),
            recording=self.recorder.path.name
            if self.recorder is not None and self.recorder.path is not None
            else None,
            extra={
                "odometry distance": f"{self._pose.distance:.2f} m" if self._pose else "n/a",
                "pipeline mode": f"{self.pipeline_mode} ({self.pipeline_mode_reason})",
                "frames dropped before inference": self.pipeline.dropped().get("inference", 0),
            },
        )

    def write_report(
        self, folder: Path, layer: MapLayer | None = None, summary: MissionSummary | None = None
    ) -> Path:
        """Write the report folder, with one polar plot per look-around."""
        from rover_fw.runtime.look_around_plot import plot_look_around  # noqa: PLC0415 - matplotlib

        summary = summary or self.summary()
        folder.mkdir(parents=True, exist_ok=True)
        for i, result in enumerate(self.log.look_arounds):
            name = f"look_around_{i}.png"
            plot_look_around(result, folder / name)
            summary.look_around_plots.append(name)
        return write_report(summary, folder, layer)
