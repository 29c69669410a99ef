"""2D LiDAR over pyserial with lds2d's protocol decoders: the safety kill-switch's eyes.

``lds2d:MODEL:PORT[:BAUD]``: MODEL is an lds2d model name of the LDROBOT family
(LD06, LD19, LD14P, STL19P: free-running 47-byte packets) or SLAMTEC RPLIDAR
(RPLIDAR_A1, RPLIDAR_C1: started with lds2d's SCAN request). The baud rate
defaults to lds2d's for the model.

An RPLIDAR A1's motor is switched by the DTR line of its USB adapter (clear = run,
as in SLAMTEC's SDK). Ports without modem lines (a pty, some USB bridges) refuse
the ioctl with ENOTTY/EINVAL; that is counted as ``dtr_unsupported`` and the
driver carries on, since a self-powered motor still spins.

A reader thread owns the port: bounded reads, framing with every rejected byte
counted, revolutions assembled into :class:`hal.types.LaserScan`. A silent port
(no valid packet for ``lidar.restart_after_s``) is restarted: RPLIDAR gets STOP and
SCAN again, an LD06 port is reopened.
"""

from __future__ import annotations

import threading
from typing import Any

import serial
from lds2d.core import LidarDriver, available_models, driver_for
from lds2d.drivers import ldrobot_ld14p, rplidar

from drivers.clock import SystemClock
from drivers.lidar.framing import Ld06Framer, RplidarFramer
from drivers.lidar.revolution import RevolutionAssembler
from hal.devicestring import DeviceSpec
from hal.interfaces import Clock, Lidar
from hal.settings import DeviceSettings, LidarSettings
from hal.types import LaserScan

_READ_TIMEOUT_S = 0.05


class LidarModelError(ValueError):
    """A model name lds2d does not know, or one this driver has no framer for."""


class _PortTransport:
    """The read/write/close object lds2d's drivers expect, over our open port."""

    def __init__(self, port: serial.Serial) -> None:
        self._port = port

    def write(self, data: bytes) -> int:
        n = self._port.write(data)
        self._port.flush()
        return int(n or 0)

    def read(self, size: int) -> bytes:
        return bytes(self._port.read(size))

    def close(self) -> None:
        self._port.close()


def _family(model: str) -> tuple[str, type[LidarDriver]]:
    cls = driver_for(model)
    if cls is None:
        raise LidarModelError(
            f"LiDAR model {model!r} is unknown to lds2d; known: {', '.join(available_models())}"
        )
    if issubclass(cls, ldrobot_ld14p.LD14P):
        return "ldrobot", cls
    if issubclass(cls, rplidar.RPLIDAR_A1):
        return "rplidar", cls
    raise LidarModelError(
        f"LiDAR model {model!r} ({cls.MODEL_NAME}) has no framer here; supported: "
        "LD06, LD19, LD14P, STL19P, RPLIDAR_A1, RPLIDAR_C1"
    )


class Lds2dLidar(Lidar):
    """``lds2d:`` backend of :class:`hal.interfaces.Lidar`."""

    def __init__(
        self,
        model: str,
        port: str,
        baud: int | None = None,
        settings: LidarSettings | None = None,
        clock: Clock | None = None,
    ) -> None:
        super().__init__()
        self.family, self._driver_cls = _family(model)
        self.model = model
        self.port_name = port
        self.baud = baud or self._driver_cls.DEFAULT_BAUD
        self.settings = settings or LidarSettings()
        self.clock = clock or SystemClock()
        self._framer: Ld06Framer | RplidarFramer = (
            RplidarFramer(self.health) if self.family == "rplidar" else Ld06Framer(self.health)
        )
        self._assembler = RevolutionAssembler(self.settings, self.health)
        self._scan: LaserScan | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._closed = False
        self._port: serial.Serial | None = None
        self._open()  # a wrong port name is an error at start-up, not a silent retry
        self._thread = threading.Thread(target=self._run, name=f"lidar-{model}", daemon=True)
        self._thread.start()

    @classmethod
    def from_spec(
        cls,
        spec: DeviceSpec,
        config: DeviceSettings | None = None,
        clock: Clock | None = None,
        **_: object,
    ) -> Lds2dLidar:
        baud = spec.args.get("baud")
        return cls(
            str(spec.args["model"]),
            str(spec.args["port"]),
            int(baud) if baud is not None else None,
            (config or DeviceSettings()).lidar,
            clock,
        )

    # -- Lidar -----------------------------------------------------------------------------
    def scan(self) -> LaserScan | None:
        with self._lock:
            return self._scan

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        self._thread.join(timeout=2.0)
        if self._port is not None and self.family == "rplidar":
            try:
                self._lds(self._port).stop()
                self._set_dtr(self._port, True)  # motor off
            except (serial.SerialException, OSError) as exc:
                self.health.error("write_errors", f"stopping {self.model}: {exc!r}")
        self._close_port()

    # -- port ---------------------------------------------------------------------------------
    def _lds(self, port: serial.Serial) -> Any:
        return self._driver_cls(_PortTransport(port))

    def _set_dtr(self, port: serial.Serial, level: bool) -> None:
        try:
            port.dtr = level
        except OSError as exc:
            self.health.error(
                "dtr_unsupported", f"{self.port_name}: setting DTR failed ({exc}); continuing"
            )

    def _open(self) -> None:
        port = serial.Serial(self.port_name, self.baud, timeout=_READ_TIMEOUT_S)
        self._port = port
        self._assembler.restart()
        self._framer.reset()
        if self.family == "rplidar":
            self._set_dtr(port, False)  # motor on
            self._start_scan(port)

    def _start_scan(self, port: serial.Serial) -> None:
        lds = self._lds(port)
        lds.stop()
        port.reset_input_buffer()
        lds.start()
        self._framer.reset()

    def _close_port(self) -> None:
        port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except (serial.SerialException, OSError) as exc:
                self.health.error("read_errors", f"closing {self.port_name}: {exc!r}")

    # -- reader -----------------------------------------------------------------------------------
    def _run(self) -> None:
        last_valid = self.clock.now()
        while not self._stop.is_set():
            try:
                last_valid = self._step(last_valid)
            except (serial.SerialException, OSError) as exc:
                self.health.error("read_errors", f"{self.port_name}: {exc!r}")
                self._close_port()
                self._stop.wait(self.settings.restart_after_s)
                last_valid = self.clock.now()

    def _step(self, last_valid: float) -> float:
        """One bounded read; returns the time of the newest valid data."""
        if self._port is None:
            self._open()
            self.health.count("reopened")
        data = self._port.read(max(1, self._port.in_waiting))  # type: ignore[union-attr]
        now = self.clock.now()
        if data:
            samples = self._framer.feed(data)
            if samples:
                last_valid = now
                self._publish(self._assembler.add(samples, now))
        if now - last_valid > self.settings.restart_after_s:
            self._restart()
            last_valid = self.clock.now()
        return last_valid

    def _publish(self, scans: list[LaserScan]) -> None:
        if scans:
            with self._lock:
                self._scan = scans[-1]

    def _restart(self) -> None:
        self.health.error(
            "restarts", f"no valid data from {self.port_name} for {self.settings.restart_after_s} s"
        )
        if self.family == "rplidar" and self._port is not None:
            self._start_scan(self._port)
            self._assembler.restart()
        else:
            self._close_port()
