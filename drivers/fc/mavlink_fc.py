"""Flight controller over MAVLink 2: heading, yaw rate and IMU with link supervision.

We appear on the link as an onboard computer (MAV_TYPE_ONBOARD_CONTROLLER,
component fc.component_id) sending HEARTBEAT at ``fc.heartbeat_rate_hz``. Once the
autopilot's heartbeat is seen, ATTITUDE and the configured IMU message are
requested with MAV_CMD_SET_MESSAGE_INTERVAL (COMMAND_LONG) and re-sent until a
COMMAND_ACK answers them, a bounded number of times; they are requested again
whenever the link comes back, because an autopilot that rebooted forgot them.

One worker thread owns the connection: it waits for bytes with a bounded select,
hands every decoded message to :class:`MavlinkMessageHandler`, and does the periodic
work, so the getters never block and nothing touches the socket concurrently.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

from drivers.clock import SystemClock
from drivers.fc.connection import open_connection
from drivers.fc.mavlink2 import dialect
from drivers.fc.mavlink_decoder import MavlinkMessageHandler
from hal.devicestring import DeviceSpec
from hal.interfaces import Clock, FlightController
from hal.settings import DeviceSettings, Fc
from hal.types import Attitude, ImuSample

_POLL_S = 0.05  # longest wait for bytes before the periodic work runs again
_DRAIN_LIMIT = 200  # messages handled per wake-up before the periodic work runs
_REOPEN_AFTER_S = 1.0  # wait before reopening a connection that raised
_ACK_RETRY_S = 1.0


@dataclass
class IntervalRequest:
    """State of one SET_MESSAGE_INTERVAL request."""

    message: str
    message_id: int
    interval_us: int
    attempts: int = 0
    next_try: float = 0.0
    result: int | None = None  # MAV_RESULT once acknowledged

    @property
    def status(self) -> str:
        if self.result is None:
            return "pending"
        return "accepted" if self.result == dialect().MAV_RESULT_ACCEPTED else "rejected"


class MavlinkFlightController(FlightController):
    """``mavlink:`` backend of :class:`hal.interfaces.FlightController`."""

    def __init__(
        self,
        args: dict[str, str | int],
        settings: Fc | None = None,
        clock: Clock | None = None,
    ) -> None:
        super().__init__()
        self.settings = settings or Fc()
        self.clock = clock or SystemClock()
        self._args = dict(args)
        self.handler = MavlinkMessageHandler(
            self.health, self.settings.system_id, self.settings.imu_message
        )
        self._requests = self._make_requests()
        self._conn: Any = open_connection(
            self._args, self.settings.system_id, self.settings.component_id
        )
        self._stop = threading.Event()
        self._closed = False
        self._link_up = False
        self._ever_up = False
        self._next_heartbeat = 0.0
        self._thread = threading.Thread(target=self._run, name="mavlink-fc", daemon=True)
        self._thread.start()

    @classmethod
    def from_spec(
        cls,
        spec: DeviceSpec,
        config: DeviceSettings | None = None,
        clock: Clock | None = None,
        **_: object,
    ) -> MavlinkFlightController:
        return cls(dict(spec.args), (config or DeviceSettings()).fc, clock)

    # -- FlightController ------------------------------------------------------
    def attitude(self) -> Attitude | None:
        return self.handler.attitude()

    def imu(self) -> ImuSample | None:
        return self.handler.imu()

    def link_ok(self) -> bool:
        stamp = self.handler.heartbeat_stamp()
        return stamp is not None and self.clock.now() - stamp <= self.settings.link_timeout_s

    def interval_status(self) -> dict[str, str]:
        """Per requested message: ``pending``, ``accepted`` or ``rejected`` by the autopilot."""
        return {r.message: r.status for r in self._requests}

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._close_connection()

    # -- worker ----------------------------------------------------------------------
    def _make_requests(self) -> list[IntervalRequest]:
        mav = dialect()
        wanted = (
            ("ATTITUDE", self.settings.attitude_rate_hz),
            (self.settings.imu_message, self.settings.imu_rate_hz),
        )
        return [
            IntervalRequest(name, getattr(mav, f"MAVLINK_MSG_ID_{name}"), round(1e6 / hz))
            for name, hz in wanted
        ]

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                if self._conn is None:
                    self._conn = open_connection(
                        self._args, self.settings.system_id, self.settings.component_id
                    )
                    self.health.count("reopened")
                self._periodic(self.clock.now())
                if self._conn.select(_POLL_S):
                    self._drain()
            except Exception as exc:  # a dead port or socket must not end supervision
                self.health.error("link_error", f"MAVLink connection {self._args}: {exc!r}")
                self._close_connection()
                self._stop.wait(_REOPEN_AFTER_S)

    def _drain(self) -> None:
        for _ in range(_DRAIN_LIMIT):
            msg = self._conn.recv_msg()
            if msg is None:
                return
            self.handler.handle(msg, self.clock.now())

    def _periodic(self, now: float) -> None:
        if now >= self._next_heartbeat:
            mav = dialect()
            self._conn.mav.heartbeat_send(
                mav.MAV_TYPE_ONBOARD_CONTROLLER,
                mav.MAV_AUTOPILOT_INVALID,
                0,
                0,
                mav.MAV_STATE_ACTIVE,
            )
            self.health.count("heartbeat_sent")
            self._next_heartbeat = now + 1.0 / self.settings.heartbeat_rate_hz
        self._supervise_link()
        if self._link_up:
            self._request_intervals(now)

    def _supervise_link(self) -> None:
        up = self.link_ok()
        if up and not self._link_up:
            self.health.count("link_regained" if self._ever_up else "link_up")
            self._ever_up = True
            self._rearm_requests()
        elif not up and self._link_up:
            self.health.error(
                "link_lost",
                f"no HEARTBEAT from system {self.settings.system_id} "
                f"for {self.settings.link_timeout_s} s",
            )
        self._link_up = up

    def _rearm_requests(self) -> None:
        self.handler.clear_acks()
        for request in self._requests:
            request.attempts = 0
            request.next_try = 0.0
            request.result = None

    def _request_intervals(self, now: float) -> None:
        mav = dialect()
        component = self.handler.autopilot_component() or mav.MAV_COMP_ID_AUTOPILOT1
        for request in self._requests:
            if request.result is not None:
                continue
            ack = self.handler.ack(mav.MAV_CMD_SET_MESSAGE_INTERVAL)
            if ack is not None and request.attempts > 0:
                # Acks carry no message id: the oldest pending request owns the newest ack.
                request.result = ack.result
                self.handler.clear_acks()
                if request.status == "rejected":
                    self.health.error(
                        "interval_rejected",
                        f"autopilot rejected SET_MESSAGE_INTERVAL {request.message} "
                        f"(MAV_RESULT {ack.result})",
                    )
                continue
            if now < request.next_try:
                return  # one request in flight at a time, so each ack is attributable
            if request.attempts >= self.settings.command_retries:
                if request.attempts == self.settings.command_retries:
                    self.health.error(
                        "interval_unacknowledged",
                        f"no COMMAND_ACK for SET_MESSAGE_INTERVAL {request.message} "
                        f"after {request.attempts} tries",
                    )
                    request.attempts += 1
                continue
            self._conn.mav.command_long_send(
                self.settings.system_id,
                component,
                mav.MAV_CMD_SET_MESSAGE_INTERVAL,
                0,
                request.message_id,
                request.interval_us,
                0,
                0,
                0,
                0,
                0,
            )
            request.attempts += 1
            request.next_try = now + _ACK_RETRY_S
            self.health.count("interval_request")
            return

    def _close_connection(self) -> None:
        conn, self._conn = self._conn, None
        if conn is not None:
            try:
                conn.close()
            except OSError as exc:
                self.health.error("link_error", f"closing MAVLink connection: {exc!r}")
