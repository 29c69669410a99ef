"""A simulated autopilot on the far side of the FC wire (loopback UDP or a pty).

It behaves like ArduPilot/PX4 towards a companion computer: HEARTBEAT at 1 Hz,
no telemetry streams until asked, MAV_CMD_SET_MESSAGE_INTERVAL honoured and
answered with COMMAND_ACK, and ATTITUDE plus RAW_IMU / SCALED_IMU / HIGHRES_IMU
published from a heading source with seeded noise and gyro drift. Fault hooks:
``silence()`` (link loss), ``drop_commands()`` (no acks), ``inject()`` (raw bytes),
``freeze_heading()`` (a stuck estimator: the same sample, freshly stamped) and
``offset_heading()`` (the heading jumps).
"""

from __future__ import annotations

import threading
from typing import Any, Literal

from drivers.clock import SystemClock
from drivers.fc.mavlink2 import dialect, mavutil
from drivers.fc.mavlink_decoder import STANDARD_GRAVITY
from hal.interfaces import Clock
from hal.types import wrap_angle
from sim_hal.fc.noise import FcNoise, NoiseModel
from sim_hal.fc.pty_port import PtyMavlinkPort
from sim_hal.fc.sources import HeadingSample, HeadingSource, Vector3

LOOPBACK = "127.0.0.1"
Link = Literal["udpin", "udpout", "tcpin", "pty"]
_MAX_WAIT_S = 0.01
_MG = STANDARD_GRAVITY / 1000.0
STREAMABLE = ("ATTITUDE", "RAW_IMU", "SCALED_IMU", "HIGHRES_IMU")


def _flu_to_frd(v: Vector3) -> Vector3:
    return (v[0], -v[1], -v[2])


class SimFlightController:
    """MAVLink 2 vehicle (system ``system_id``, component 1) fed by ``heading_source``.

    ``link``: ``udpin`` binds 127.0.0.1:``port`` (0 picks a free port, see
    :attr:`port`) and answers whoever talks to it; ``udpout`` sends to
    127.0.0.1:``port``; ``tcpin`` listens on 127.0.0.1:``port`` like SITL's
    serial0; ``pty`` serves a serial line at :attr:`device`.
    """

    def __init__(
        self,
        heading_source: HeadingSource,
        *,
        link: Link = "udpin",
        port: int = 0,
        clock: Clock | None = None,
        noise: FcNoise | None = None,
        system_id: int = 1,
        heartbeat_hz: float = 1.0,
    ) -> None:
        self.source = heading_source
        self.clock = clock or SystemClock()
        self.noise = NoiseModel(noise or FcNoise())
        self.system_id = system_id
        self.heartbeat_period = 1.0 / heartbeat_hz
        self.device: str | None = None
        self.conn = self._open(link, port)
        self.port: int | None = None
        if link in ("udpin", "udpout"):
            self.port = self.conn.port.getsockname()[1]
        elif link == "tcpin":
            self.port = self.conn.listen.getsockname()[1]
        self.intervals_us: dict[str, int] = {}  # message name -> interval, set by requests
        self.companion_heartbeats = 0
        self.bad_data = 0
        self._due: dict[str, float] = {}
        self._silent = threading.Event()
        self._drop_commands = threading.Event()
        self._frozen: HeadingSample | None = None
        self._freeze_next = False
        self._yaw_offset = 0.0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._start = self.clock.now()
        self._next_heartbeat = self._start
        self._thread = threading.Thread(target=self._run, name="sim-fc", daemon=True)
        self._thread.start()

    def _open(self, link: Link, port: int) -> Any:
        if link == "pty":
            conn = PtyMavlinkPort(self.system_id, 1)
            self.device = conn.device
            return conn
        if link not in ("udpin", "udpout", "tcpin"):
            raise ValueError(f"link {link!r} is not one of udpin, udpout, tcpin, pty")
        if link == "udpout" and not port:
            raise ValueError("udpout needs the port the driver listens on")
        return mavutil.mavlink_connection(
            f"{link}:{LOOPBACK}:{port}", source_system=self.system_id, source_component=1
        )

    # -- fault hooks -------------------------------------------------------------------
    def silence(self, silent: bool = True) -> None:
        """Stop (or resume) sending anything, as if the cable were pulled."""
        if silent:
            self._silent.set()
        else:
            self._silent.clear()

    def drop_commands(self, drop: bool = True) -> None:
        """Ignore (or again answer) COMMAND_LONG, like firmware without the command."""
        if drop:
            self._drop_commands.set()
        else:
            self._drop_commands.clear()

    def freeze_heading(self, frozen: bool = True) -> None:
        """Publish the next heading sample for ever (or again the live one), freshly stamped."""
        with self._lock:
            self._freeze_next = frozen
            if not frozen:
                self._frozen = None

    def offset_heading(self, radians: float) -> None:
        """Add ``radians`` to every yaw published from now on (0 ends the jump)."""
        with self._lock:
            self._yaw_offset = radians

    def _heading(self) -> HeadingSample:
        """The source's sample as the faults leave it; called with the lock held."""
        if self._frozen is None:
            sample = self.source()
            if self._freeze_next:
                self._frozen = sample
        else:
            sample = self._frozen
        yaw, yaw_rate, accel, gyro = sample
        return yaw + self._yaw_offset, yaw_rate, accel, gyro

    def inject(self, raw: bytes) -> None:
        """Write raw bytes (garbage, corrupted packets) onto the wire."""
        with self._lock:
            self.conn.write(raw)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.conn.close()

    def __enter__(self) -> SimFlightController:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- vehicle loop --------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            now = self.clock.now()
            self.noise.advance(now)
            if not self._silent.is_set():
                self._publish(now)
            wait = min([_MAX_WAIT_S, *(due - now for due in self._due.values())])
            if self.conn.select(max(wait, 0.0)):
                self._receive()

    def _receive(self) -> None:
        while (msg := self.conn.recv_msg()) is not None:
            if self._silent.is_set():
                continue
            kind = msg.get_type()
            if kind == "BAD_DATA":
                self.bad_data += 1
            elif kind == "HEARTBEAT":
                self.companion_heartbeats += 1
            elif (
                kind == "COMMAND_LONG"
                and msg.target_system in (0, self.system_id)
                and not self._drop_commands.is_set()
            ):
                self._command(msg)

    def _command(self, msg: Any) -> None:
        mav = dialect()
        result = mav.MAV_RESULT_UNSUPPORTED
        if msg.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = mav.mavlink_map.get(int(msg.param1))
            name = getattr(name, "msgname", None) if name is not None else None
            if name in STREAMABLE:
                interval = int(msg.param2)
                with self._lock:
                    if interval < 0:
                        self.intervals_us.pop(name, None)
                        self._due.pop(name, None)
                    else:
                        self.intervals_us[name] = interval or 100_000  # 0: default 10 Hz
                        self._due[name] = self.clock.now()
                result = mav.MAV_RESULT_ACCEPTED
        with self._lock:
            self.conn.mav.command_ack_send(
                msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )

    def _publish(self, now: float) -> None:
        mav = dialect()
        with self._lock:
            if now >= self._next_heartbeat:
                self.conn.mav.heartbeat_send(
                    mav.MAV_TYPE_GROUND_ROVER,
                    mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                    mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    0,
                    mav.MAV_STATE_ACTIVE,
                )
                self._next_heartbeat = now + self.heartbeat_period
            due = [name for name, t in self._due.items() if now >= t]
            if not due:
                return
            truth = self._heading()
            for name in due:
                self._send(name, now, truth)
                self._due[name] = max(self._due[name] + self.intervals_us[name] * 1e-6, now)

    def _send(self, name: str, now: float, truth: HeadingSample) -> None:
        yaw, yaw_rate, accel, gyro = truth
        mav = self.conn.mav
        boot_ms = int((now - self._start) * 1000) & 0xFFFFFFFF
        if name == "ATTITUDE":
            g = _flu_to_frd(self.noise.gyro(gyro))
            heading = -wrap_angle(self.noise.yaw(yaw))  # an autopilot's yaw is in [-pi, pi]
            mav.attitude_send(
                boot_ms, 0.0, 0.0, heading, g[0], g[1], -self.noise.yaw_rate(yaw_rate)
            )
            return
        a = _flu_to_frd(self.noise.accel(accel))
        g = _flu_to_frd(self.noise.gyro(gyro))
        if name == "HIGHRES_IMU":
            mav.highres_imu_send(
                int((now - self._start) * 1e6), *a, *g, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0x3F
            )
            return
        milli = [round(v / _MG) for v in a] + [round(v * 1000.0) for v in g]
        milli = [max(-32768, min(32767, v)) for v in milli]
        if name == "RAW_IMU":
            mav.raw_imu_send(int((now - self._start) * 1e6), *milli, 0, 0, 0)
        else:
            mav.scaled_imu_send(boot_ms, *milli, 0, 0, 0)
