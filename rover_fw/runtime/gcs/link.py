"""The ground-station endpoint: one thread that sends telemetry and accepts commands.

The firmware hands it a snapshot provider and command callbacks; the link
never touches a driver. Everything that arrives is checked and counted in
:attr:`GcsLink.health`: garbage datagrams, bad, missing or replayed signatures,
packets from a system or peer not allowed, commands for another system, manual
input outside manual mode. None of it raises.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from hal.interfaces import Clock, Device
from hal.types import MotionCommand
from rover_fw.config.gcs_endpoint import Endpoint, parse_endpoint
from rover_fw.config.schema import Gcs
from rover_fw.runtime.gcs import messages
from rover_fw.runtime.gcs.manual import (
    ManualControlError,
    ManualInput,
    ManualScale,
    motion_from_axes,
)
from rover_fw.runtime.gcs.modes import GcsMode, requested_mode
from rover_fw.runtime.gcs.signing import load_key
from rover_fw.runtime.gcs.snapshot import TelemetrySnapshot
from rover_fw.runtime.gcs.transport import MavlinkTransport
from statemachine.table import MANUAL

log = logging.getLogger(__name__)

POLL_S = 0.02  # longest sleep in select: the deadman and queued texts are served this often
STATUSTEXT_QUEUE = 64


@dataclass(frozen=True)
class GcsCallbacks:
    """What the firmware does on a ground station's behalf.

    ``request_mode`` returns whether the mode was entered (False: refused,
    e.g. AUTO without a target). ``estop`` must stop the wheels and hold.
    ``manual`` (optional) gets each accepted MANUAL_CONTROL, and a zero when
    the deadman expires; the runtime may poll :meth:`GcsLink.manual_command`
    instead.
    """

    request_mode: Callable[[GcsMode], bool]
    estop: Callable[[], None]
    manual: Callable[[MotionCommand], None] | None = None


class GcsLink(Device):
    """MAVLink 2 endpoint presenting the rover as a ground rover (see docs/gcs.md)."""

    def __init__(
        self,
        settings: Gcs,
        telemetry: Callable[[], TelemetrySnapshot],
        callbacks: GcsCallbacks,
        clock: Clock | None = None,
    ) -> None:
        super().__init__()
        if settings.endpoint is None:
            raise ValueError("gcs.endpoint is null: the ground-station link is disabled")
        self.settings = settings
        self.endpoint: Endpoint = parse_endpoint(settings.endpoint)
        self._telemetry = telemetry
        self._callbacks = callbacks
        self._now = clock.now if clock is not None else time.monotonic
        self._scale = ManualScale(settings.manual_max_speed_m_s, settings.manual_max_yaw_rate_rad_s)
        self.manual = ManualInput(settings.manual_timeout_s)
        key = load_key(settings.signing_key) if settings.signing_key else None
        self.transport = MavlinkTransport(
            self.endpoint,
            settings.system_id,
            settings.component_id,
            self.health,
            key=key,
            link_id=settings.link_id,
            allowed_peers=settings.allowed_peers,
        )
        self.signed = key is not None

        self._boot = time.monotonic()
        self._texts: deque[tuple[int, str]] = deque(maxlen=STATUSTEXT_QUEUE)
        self._texts_lock = threading.Lock()
        self._text_id = 0
        self._last: TelemetrySnapshot | None = None
        self._scores_key: tuple[int, float] | None = None
        self._refusal_reported = False
        self._gcs_heartbeat: float | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._closed = False

    # --- public API -------------------------------------------------------------------------

    def start(self) -> GcsLink:
        """Run the link on its own daemon thread until :meth:`close`."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="gcs-link", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.transport.close()

    def manual_command(self, now: float | None = None) -> MotionCommand:
        """The manual command to drive with now: zero once it is older than the deadman."""
        return self.manual.command(self._now() if now is None else now)

    def post_statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """Queue a STATUSTEXT (thread-safe); sent by the link thread on its next pass."""
        with self._texts_lock:
            if len(self._texts) == self._texts.maxlen:
                self.health.count("statustext_dropped")
            self._texts.append((severity, text))

    def gcs_heartbeat_age(self) -> float | None:
        """Seconds since a ground station's HEARTBEAT, ``None`` before the first."""
        return None if self._gcs_heartbeat is None else time.monotonic() - self._gcs_heartbeat

    def local_address(self) -> tuple[str, int]:
        """The bound socket address (for ``udpin:127.0.0.1:0`` in tests)."""
        return self.transport.local_address()

    # --- thread -----------------------------------------------------------------------------

    def _run(self) -> None:
        heartbeat_period = 1.0 / self.settings.heartbeat_rate_hz
        telemetry_period = 1.0 / self.settings.telemetry_rate_hz
        next_heartbeat = next_telemetry = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_heartbeat:
                next_heartbeat = _advance(next_heartbeat, heartbeat_period, now)
                snap = self._snapshot()
                if snap is not None:
                    self._send(messages.heartbeat(snap))
            if now >= next_telemetry:
                next_telemetry = _advance(next_telemetry, telemetry_period, now)
                snap = self._snapshot()
                if snap is not None:
                    self._send_telemetry(snap)
            self._serve_deadman()
            self._send_texts()
            wait = min(next_heartbeat, next_telemetry) - time.monotonic()
            for msg in self.transport.receive(max(0.0, min(POLL_S, wait))):
                self._dispatch(msg)

    def _snapshot(self) -> TelemetrySnapshot | None:
        try:
            snap = self._telemetry()
        except Exception as exc:  # the provider is firmware code: never let it stop the link
            self.health.error("telemetry_error", f"telemetry provider raised {exc!r}")
            return None
        self._announce_changes(snap)
        self._last = snap
        return snap

    def _announce_changes(self, snap: TelemetrySnapshot) -> None:
        last = self._last
        if last is None or snap.state != last.state:
            text = f"state {snap.state}" if last is None else f"state {last.state} -> {snap.state}"
            self.post_statustext(text, mavlink.MAV_SEVERITY_NOTICE)
            self._refusal_reported = False
            if last is not None and last.state == MANUAL:
                self.manual.clear()
        previous = None if last is None else last.halt_reason
        if snap.halt_reason != previous:
            if snap.halt_reason is not None:
                self.post_statustext(f"halt: {snap.halt_reason}", mavlink.MAV_SEVERITY_WARNING)
            elif last is not None:
                self.post_statustext("halt cleared", mavlink.MAV_SEVERITY_NOTICE)

    def _boot_ms(self) -> int:
        return int((time.monotonic() - self._boot) * 1000) & 0xFFFFFFFF

    def _send_telemetry(self, snap: TelemetrySnapshot) -> None:
        ms = self._boot_ms()
        out = [
            messages.sys_status(snap, self.transport.error_count()),
            messages.attitude(snap, ms),
            messages.vfr_hud(snap),
            messages.local_position_ned(snap, ms),
            *messages.wheel_values(snap, ms),
            *messages.reject_values(snap, ms),
        ]
        perception = snap.perception
        if perception is not None and (perception.seq, perception.stamp) != self._scores_key:
            self._scores_key = (perception.seq, perception.stamp)
            out.extend(messages.tile_scores(perception, ms))
        for msg in out:
            if msg is not None:
                self._send(msg)

    def _send_texts(self) -> None:
        while True:
            with self._texts_lock:
                if not self._texts:
                    return
                severity, text = self._texts.popleft()
            self._text_id = self._text_id % 65535 + 1
            for msg in messages.statustext(text, severity, self._text_id):
                self._send(msg)
            self.health.count("statustext")

    def _send(self, msg: mavlink.MAVLink_message) -> None:
        self.transport.send(msg)

    def _serve_deadman(self) -> None:
        if self.manual.expire(self._now()):
            self.health.count("manual_timeout")
            self._deliver_manual(MotionCommand(stamp=self._now()))

    def _deliver_manual(self, cmd: MotionCommand) -> None:
        if self._callbacks.manual is None:
            return
        try:
            self._callbacks.manual(cmd)
        except Exception as exc:
            self.health.error("handler_error", f"manual callback raised {exc!r}")

    # --- receiving --------------------------------------------------------------------------

    def _dispatch(self, msg: mavlink.MAVLink_message) -> None:
        kind = msg.get_type()
        sender = msg.get_srcSystem()
        if sender not in self.settings.allowed_system_ids:
            self.health.error(
                "unauthorized_system",
                f"{kind} from system {sender} dropped: gcs.allowed_system_ids is "
                f"{list(self.settings.allowed_system_ids)}",
            )
            return
        try:
            if kind == "HEARTBEAT":
                self._on_heartbeat(msg)
            elif kind == "MANUAL_CONTROL":
                self._on_manual_control(msg)
            elif kind == "SET_MODE":
                self._on_set_mode(msg)
            elif kind in ("COMMAND_LONG", "COMMAND_INT"):
                self._on_command(msg)
            else:
                self.health.count("ignored")
        except Exception as exc:  # a bug in one handler must not stop the link
            self.health.error("handler_error", f"{kind} handler raised {exc!r}")

    def _for_us(self, target_system: int, target_component: int | None = None) -> bool:
        ours = target_system == self.settings.system_id and target_component in (
            None,
            0,
            self.settings.component_id,
        )
        if not ours:
            self.health.count("other_target")
        return ours

    def _on_heartbeat(self, msg: mavlink.MAVLink_message) -> None:
        if msg.get_srcSystem() != self.settings.system_id:
            self._gcs_heartbeat = time.monotonic()
            self.health.count("gcs_heartbeat")

    def _on_manual_control(self, msg: mavlink.MAVLink_message) -> None:
        if not self._for_us(msg.target):
            return
        snap = self._snapshot()
        if snap is None or snap.state != MANUAL:
            state = "unknown" if snap is None else snap.state
            self.health.error("manual_refused", f"MANUAL_CONTROL refused in state {state}")
            if not self._refusal_reported:
                self._refusal_reported = True
                self.post_statustext(
                    f"MANUAL_CONTROL ignored: state {state}, not manual",
                    mavlink.MAV_SEVERITY_WARNING,
                )
            return
        try:
            cmd = motion_from_axes(msg.x, msg.y, msg.r, self._scale, self._now())
        except ManualControlError as exc:
            self.health.error("manual_out_of_range", str(exc))
            return
        self.manual.accept(cmd, self._now())
        self.health.count("manual_accepted")
        self._deliver_manual(cmd)

    def _on_set_mode(self, msg: mavlink.MAVLink_message) -> None:
        if not self._for_us(msg.target_system):
            return
        custom = msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        mode = requested_mode(msg.custom_mode) if custom else None
        result = self._enter(mode, f"SET_MODE custom_mode={msg.custom_mode}")
        self._ack(mavlink.MAVLINK_MSG_ID_SET_MODE, result, msg)

    def _on_command(self, msg: mavlink.MAVLink_message) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        if msg.command == mavlink.MAV_CMD_DO_SET_MODE:
            finite = math.isfinite(msg.param1) and abs(msg.param1) < 2**31
            custom = finite and int(msg.param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            mode = requested_mode(msg.param2) if custom else None
            result = self._enter(mode, f"DO_SET_MODE param1={msg.param1} param2={msg.param2}")
        elif msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            result = self._arm_disarm(msg.param1)
        else:
            self.health.count("command_unsupported")
            result = mavlink.MAV_RESULT_UNSUPPORTED
        self._ack(msg.command, result, msg)

    def _enter(self, mode: GcsMode | None, what: str) -> int:
        if mode is None:
            self.health.error("mode_refused", f"{what}: not manual (0), hold (4) or auto (10)")
            return mavlink.MAV_RESULT_DENIED
        try:
            entered = self._callbacks.request_mode(mode)
        except Exception as exc:
            self.health.error("handler_error", f"request_mode({mode}) raised {exc!r}")
            return mavlink.MAV_RESULT_FAILED
        if not entered:
            self.health.error("mode_refused", f"{what}: the firmware refused {mode}")
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        self.health.count("mode_accepted")
        log.info("ground station: %s -> %s entered", what, mode)
        if mode is not GcsMode.MANUAL:
            self.manual.clear()
        self.post_statustext(f"mode {mode} requested by ground station")
        return mavlink.MAV_RESULT_ACCEPTED

    def _arm_disarm(self, param1: float) -> int:
        if param1 != 0.0:  # arming: motion is enabled by choosing a mode, not by arming
            self.health.error("arm_refused", "arming is not a command here: choose MANUAL or AUTO")
            return mavlink.MAV_RESULT_DENIED
        self.manual.clear()
        self.health.count("estop")
        log.warning("ground station: E-STOP (disarm)")
        try:
            self._callbacks.estop()
        except Exception as exc:
            self.health.error("handler_error", f"estop raised {exc!r}")
            return mavlink.MAV_RESULT_FAILED
        self._deliver_manual(MotionCommand(stamp=self._now()))
        self.post_statustext("E-STOP from ground station", mavlink.MAV_SEVERITY_CRITICAL)
        return mavlink.MAV_RESULT_ACCEPTED

    def _ack(self, command: int, result: int, request: mavlink.MAVLink_message) -> None:
        self._send(
            mavlink.MAVLink_command_ack_message(
                command, result, 0, 0, request.get_srcSystem(), request.get_srcComponent()
            )
        )


def _advance(deadline: float, period: float, now: float) -> float:
    """Next deadline on the fixed grid, skipping missed ticks instead of bursting."""
    deadline += period
    return deadline if deadline > now else now + period
