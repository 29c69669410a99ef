"""A simulated LiDAR on a pseudo-terminal, speaking the device's own serial protocol.

The driver opens :attr:`PtyLidar.port` like the rover's /dev/ttyUSB0. Ranges come
from ``range_source(angles)``: angles in rad CCW from the sensor's forward axis,
ranges in m (nan, inf or <= 0 for no return); the world plugs in its ray caster.
An LD06 streams from power-on; an RPLIDAR A1 waits for SCAN and stops on STOP.
Fault hooks: :meth:`garble` corrupts packets and mixes garbage bytes into the
stream, :meth:`hold` stalls it, :meth:`mask_rays` loses chosen rays (no return),
:meth:`inject` writes raw bytes. Transmission is
paced at the scan rate and bytes nobody reads are dropped, like a UART.
"""

from __future__ import annotations

import contextlib
import errno
import itertools
import os
import threading
import tty
from collections.abc import Callable
from typing import Literal

import numpy as np

from drivers.clock import SystemClock
from hal.interfaces import Clock
from sim_hal.lidar import ld06, rplidar

RangeSource = Callable[[np.ndarray], np.ndarray]
Model = Literal["LD06", "RPLIDAR_A1"]
MAX_RANGE_MM = 12000  # both devices report nothing beyond 12 m
_TICK_S = 0.01


def revolution_mm(source: RangeSource, angles_cw_deg: np.ndarray) -> np.ndarray:
    """What the scanner measures at its clockwise device angles: mm, 0 for no return."""
    ccw = np.deg2rad(-angles_cw_deg)
    ccw = np.arctan2(np.sin(ccw), np.cos(ccw))
    ranges = np.asarray(source(ccw), dtype=float)
    if ranges.shape != ccw.shape:
        raise ValueError(f"range_source returned shape {ranges.shape}, expected {ccw.shape}")
    mm = np.where(np.isfinite(ranges) & (ranges > 0), ranges * 1000.0, 0.0)
    return np.where(mm > MAX_RANGE_MM, 0.0, mm)


class PtyLidar:
    """One simulated scanner; ``model`` picks the wire protocol."""

    def __init__(
        self,
        model: Model,
        range_source: RangeSource,
        *,
        scan_hz: float | None = None,
        samples_per_rev: int | None = None,
        clock: Clock | None = None,
        intensity: int = 200,
        seed: int = 0,
        held: bool = False,
    ) -> None:
        if model not in ("LD06", "RPLIDAR_A1"):
            raise ValueError(f"simulated LiDAR model {model!r} is not LD06 or RPLIDAR_A1")
        self.model = model
        self.source = range_source
        self.scan_hz = scan_hz or (10.0 if model == "LD06" else 5.5)
        default_samples = 456 if model == "LD06" else 360
        self.samples = samples_per_rev or default_samples
        if model == "LD06" and self.samples % ld06.POINTS_PER_PACKET:
            raise ValueError(f"LD06 samples_per_rev must be a multiple of {ld06.POINTS_PER_PACKET}")
        self.clock = clock or SystemClock()
        self.intensity = intensity
        self._rng = np.random.default_rng(seed)
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.port = os.ttyname(self._slave)
        self.revolutions = 0  # complete revolutions written
        self.packets = 0  # good packets (LD06) or nodes (RPLIDAR) written
        self.corrupted = 0  # packets written with a deliberate error
        self.dropped_bytes = 0
        self.scanning = model == "LD06"
        self.commands: list[int] = []  # RPLIDAR request bytes received, in order
        self._cmd_tail = b""
        self._corrupt_every = 0
        self._garbage_every = 0
        self._garbage_len = 0
        self._lost_rays: np.ndarray | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._held = threading.Event()
        if held:  # silent until released: opening a port flushes what was already sent
            self._held.set()
        self._thread = threading.Thread(target=self._run, name=f"sim-{model}", daemon=True)
        self._thread.start()

    # -- fault hooks -------------------------------------------------------------------
    def garble(self, corrupt_every: int = 0, garbage_every: int = 0, garbage_len: int = 7) -> None:
        """Corrupt every n-th packet and put ``garbage_len`` junk bytes before every m-th.

        Junk is chosen so it cannot be mistaken for data (no LD06 header byte; RPLIDAR
        bytes whose sync bits agree), so the count of decoded packets stays exact.
        """
        with self._lock:
            self._corrupt_every = corrupt_every
            self._garbage_every = garbage_every
            self._garbage_len = garbage_len

    def mask_rays(self, lost: np.ndarray | None) -> None:
        """Report no return on the rays where ``lost`` (one bool per sample, in
        :meth:`angles_cw_deg` order) is true, as a dirty or blocked window would; None
        restores them."""
        if lost is not None:
            lost = np.asarray(lost, dtype=bool)
            if lost.shape != (self.samples,):
                raise ValueError(f"ray mask of shape {lost.shape}, expected ({self.samples},)")
        with self._lock:
            self._lost_rays = lost

    def hold(self, held: bool = True) -> None:
        """Stop (or resume) transmitting, as if the sensor stalled; commands still count."""
        if held:
            self._held.set()
        else:
            self._held.clear()

    def inject(self, raw: bytes) -> None:
        """Write raw bytes now, between packets."""
        self._write(raw)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> PtyLidar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- device loop -----------------------------------------------------------------------
    def angles_cw_deg(self) -> np.ndarray:
        """Device angles of one revolution (clockwise degrees), as sent on the wire."""
        return np.arange(self.samples) * (360.0 / self.samples)

    def _run(self) -> None:
        period = 1.0 / self.scan_hz
        next_rev = self.clock.now()
        while not self._stop.is_set():
            self._read_commands()
            if not self.scanning or self._held.is_set():
                self._stop.wait(_TICK_S)
                next_rev = self.clock.now()
                continue
            packets = self._revolution()
            self._send_paced(packets, next_rev, period)
            next_rev += period
            self.revolutions += 1

    def _revolution(self) -> list[bytes]:
        mm = revolution_mm(self.source, self.angles_cw_deg())
        with self._lock:
            lost = self._lost_rays
        if lost is not None:
            mm = np.where(lost, 0.0, mm)
        angles = self.angles_cw_deg()
        if self.model == "LD06":
            return self._ld06_packets(angles, mm)
        return [
            rplidar.encode_rplidar_node(a, d, 47 if d > 0 else 0, i == 0)
            for i, (a, d) in enumerate(zip(angles, mm, strict=True))
        ]

    def _ld06_packets(self, angles: np.ndarray, mm: np.ndarray) -> list[bytes]:
        n = ld06.POINTS_PER_PACKET
        speed = 360.0 * self.scan_hz
        stamp_ms = round(self.clock.now() * 1000)
        packets = []
        for k in range(0, self.samples, n):
            dist = [round(v) for v in mm[k : k + n]]
            inten = [self.intensity if d > 0 else 0 for d in dist]
            packets.append(
                ld06.encode_ld06_packet(
                    speed,
                    angles[k],
                    angles[k + n - 1],
                    dist,
                    intensities=inten,
                    timestamp_ms=stamp_ms + k,
                )
            )
        return packets

    def _send_paced(self, packets: list[bytes], start: float, period: float) -> None:
        step = period / len(packets)
        i = 0
        while i < len(packets) and not self._stop.is_set():
            now = self.clock.now()
            due = min(len(packets), int((now - start) / step) + 1)
            if due > i:
                self._write(b"".join(self._faulty(p) for p in packets[i:due]))
                i = due
            self._read_commands()
            if not self.scanning or self._held.is_set():
                return
            self._stop.wait(min(_TICK_S, max(0.0, start + i * step - self.clock.now())))

    def _faulty(self, packet: bytes) -> bytes:
        with self._lock:
            corrupt, garbage, glen = self._corrupt_every, self._garbage_every, self._garbage_len
        index = self.packets + self.corrupted
        prefix = b""
        if garbage and index % garbage == garbage - 1:
            prefix = self._junk(glen)
        if corrupt and index % corrupt == corrupt - 1:
            self.corrupted += 1
            return prefix + self._corrupt(packet)
        self.packets += 1
        return prefix + packet

    def _junk(self, n: int) -> bytes:
        raw = self._rng.integers(0, 256, n, dtype=np.uint8)
        if self.model == "LD06":
            raw[raw == ld06.HEADER] = 0x00
        else:
            low = raw & 0x3
            raw[(low == 1) | (low == 2)] &= 0xFC  # sync bits equal: never a node start
        return raw.tobytes()

    def _corrupt(self, packet: bytes) -> bytes:
        bad = bytearray(packet)
        if self.model == "LD06":
            pos = int(self._rng.integers(2, len(bad) - 1))  # a payload byte: CRC must catch it
            bad[pos] ^= 1 << int(self._rng.integers(0, 8))
        else:
            bad[0] &= 0xFC  # S and !S both clear: the node fails its check
        return bytes(bad)

    def _read_commands(self) -> None:
        try:
            data = os.read(self._master, 256)
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno == errno.EIO:
                return
            raise
        if self.model != "RPLIDAR_A1":
            return
        data = self._cmd_tail + data  # a request may straddle two reads
        self._cmd_tail = data[-1:] if data[-1:] == bytes([rplidar.SYNC]) else b""
        for prev, cmd in itertools.pairwise(data):
            if prev != rplidar.SYNC:
                continue
            self.commands.append(cmd)
            if cmd in (rplidar.CMD_SCAN, rplidar.CMD_FORCE_SCAN):
                self._write(rplidar.rplidar_scan_descriptor())
                self.scanning = True
            elif cmd in (rplidar.CMD_STOP, rplidar.CMD_RESET):
                self.scanning = False

    def _write(self, raw: bytes) -> None:
        try:
            written = os.write(self._master, raw)
        except BlockingIOError:
            written = 0
        except OSError as exc:
            if exc.errno != errno.EIO:
                raise
            written = 0
        self.dropped_bytes += len(raw) - written
