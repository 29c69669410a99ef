"""Measure the firmware's control loop and the supervisor's halts with the CPUs saturated.

``python -m tests.measure.load [--seconds S] [--burners N] [--inference-ms MS]`` runs the
real :class:`~rover_fw.runtime.firmware.Firmware` (supervisor, control loop, pipeline,
GCS link) on fake devices and the system clock three times: with no extra load, with
``N`` busy processes (default: one per core; ``stress-ng --cpu N`` instead where it is
installed and ``--stress-ng`` is given), and with the same processes at nice 19. The
perception is scripted ("all free") but its inference does ``MS`` of BLAS work per
frame, as an encoder would, and every decision becomes "drive ahead". Meanwhile a box
appears 0.4 m ahead in the LiDAR scan, and the e-stop is pressed, in turn, over and
over; each time the latency to the first zero command on the ESC bus is taken. Prints
a Markdown table: the supervisor loop's tick rate and intervals, halt and e-stop
latency, and every hold the supervisor declared besides the ones caused here, with
its reason (where the rover held and said why). Loopback only; nothing is asserted."""

from __future__ import annotations

import argparse
import bisect
import os
import shutil
import statistics
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np

from drivers.clock import SystemClock
from hal.types import Frame, MotionCommand, WheelCommand
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.devices import DeviceSet
from rover_fw.runtime.failsafes import EStop, LidarProximity
from rover_fw.runtime.firmware import Firmware
from rover_fw.runtime.trips import EventKind
from tests.support import FakeCamera, FakeEsc, FakeFc, FakeLidar, ScriptedPerception, perception
from tests.support.links import free_udp_port

CAUSED = (LidarProximity.name, EStop.name)  # the holds this script causes itself
FULL_AHEAD = MotionCommand(vx=0.3)
BURNER = "while True: pass"


class TimedEsc(FakeEsc):
    """The ESC bus, remembering when each command was sent (monotonic seconds)."""

    def __init__(self, clock: SystemClock) -> None:
        super().__init__(clock)
        self.times: list[float] = []
        self.ticks: list[float] = []  # the supervisor loop's own sends (e-stop ticks at once)
        self.lock = threading.Lock()

    def send(self, command: WheelCommand) -> None:
        now = time.monotonic()
        with self.lock:
            self.times.append(now)
            self.sent.append(command)
            if threading.current_thread().name == "supervisor":
                self.ticks.append(now)

    def after(self, t: float, zero: bool) -> float | None:
        """Time of the first command sent at or after ``t`` that is (or is not) zero."""
        with self.lock:
            i = bisect.bisect_left(self.times, t)
            pairs = list(zip(self.times[i:], self.sent[i:], strict=True))
        return next((when for when, cmd in pairs if cmd.is_zero() == zero), None)


class PacedCamera(FakeCamera):
    """A camera with a new frame every ``1 / fps`` s (a small grey one; perception is scripted)."""

    def __init__(self, fps: float) -> None:
        super().__init__()
        self.period = 1.0 / fps
        self.next_at = time.monotonic()
        self.seq = 0

    def read(self, timeout: float = 1.0) -> Frame | None:
        wait = self.next_at - time.monotonic()
        if wait > timeout:
            time.sleep(timeout)
            return None
        time.sleep(max(wait, 0.0))
        self.next_at = max(self.next_at + self.period, time.monotonic())
        self.seq += 1
        return Frame(np.full((120, 160, 3), 128, np.uint8), time.monotonic(), seq=self.seq)


class BusyPerception(ScriptedPerception):
    """Scripted grids ("all free") after ``inference_ms`` of BLAS work, as an encoder costs.

    Large matrix products release the GIL while they run, as ONNX Runtime does, so
    the other threads compete for the CPUs, not for the interpreter.
    """

    def __init__(self, inference_ms: float) -> None:
        super().__init__(lambda f: perception(f.stamp, nav=1.0, target=-1.0, seq=f.seq))
        self.inference_s = inference_ms / 1000.0
        self._matrix = np.random.default_rng(0).standard_normal((256, 256)) / 16.0

    def infer(self, frame: Frame) -> Frame:
        end = time.monotonic() + self.inference_s
        while time.monotonic() < end:
            self._matrix = self._matrix @ self._matrix.T / np.linalg.norm(self._matrix)
        return frame


@dataclass
class Run:
    """What one condition measured."""

    ticks: list[float] = field(default_factory=list)
    halt_ms: list[float] = field(default_factory=list)
    estop_ms: list[float] = field(default_factory=list)
    missed: int = 0  # causes after which no zero command came within a second
    holds: Counter[str] = field(default_factory=Counter)  # other trips by check
    reasons: dict[str, str] = field(default_factory=dict)  # check -> its first reason
    overruns: int = 0


def _config() -> RoverConfig:
    return RoverConfig.model_validate(
        {
            "ablation": {"look_around": False},
            "gcs": {"endpoint": f"udpout:127.0.0.1:{free_udp_port()}"},
            "recorder": {"enabled": False},
        }
    )


def _first(probe: Callable[[], float | None], timeout: float) -> float | None:
    """The first value ``probe`` gives within ``timeout`` s (polled every ms), or None."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = probe()
        if value is not None:
            return value
        time.sleep(0.001)
    return probe()


def measure(seconds: float, inference_ms: float) -> Run:
    clock = SystemClock()
    esc, lidar = TimedEsc(clock), FakeLidar(clock)
    devices = DeviceSet(
        clock=clock, esc=esc, fc=FakeFc(clock), camera=PacedCamera(15.0), lidar=lidar
    )
    fw = Firmware(_config(), devices, BusyPerception(inference_ms), target="nothing")
    # every decision becomes "drive ahead" (as in tests/e2e/test_safety_halt.py): the box is
    # always in the commanded direction, and decisions still come only while fresh
    submit = fw.supervisor.submit
    fw.supervisor.submit = lambda cmd: submit(  # type: ignore[method-assign]
        replace(FULL_AHEAD, stamp=cmd.stamp, source_stamp=cmd.source_stamp)
    )
    run = Run()
    fw.start()
    try:
        if _first(lambda: esc.after(time.monotonic() - 0.1, zero=False), 10.0) is None:
            raise RuntimeError("the rover never started driving; nothing to halt")
        first_tick, started = len(esc.ticks), clock.now()
        t_end = time.monotonic() + seconds
        press_estop = False
        while time.monotonic() < t_end:
            # drive until a non-zero command is on the bus again, then cause a halt
            if _first(lambda: esc.after(time.monotonic() - 0.05, zero=False), 3.0) is None:
                continue
            cause = time.monotonic()
            if press_estop:
                fw.supervisor.estop("measure", "load script")
            else:
                lidar.obstacles = [(0.4, 0.0)]
            halted_at = _first(lambda t=cause: esc.after(t, zero=True), 1.0)
            if halted_at is not None:
                (run.estop_ms if press_estop else run.halt_ms).append(1000 * (halted_at - cause))
            else:
                run.missed += 1
            lidar.obstacles = []
            if press_estop:
                fw.supervisor.reset(["estop"], by="measure")
            press_estop = not press_estop
        run.ticks = esc.ticks[first_tick:]
    finally:
        fw.stop()
    run.overruns = fw.supervisor.health.snapshot().get("overrun", 0)
    for event in fw.supervisor.events():
        if event.kind is EventKind.TRIP and event.check not in CAUSED and event.time >= started:
            run.holds[event.check] += 1
            run.reasons.setdefault(event.check, event.reason)
    return run


@contextmanager
def burners(n: int, use_stress_ng: bool, nice: int = 0) -> Iterator[str]:
    """``n`` processes spinning on the CPUs (at ``nice``) for as long as the block runs."""
    if n <= 0:
        yield "no extra load"
        return
    niced = ["nice", "-n", str(nice)] if nice else []
    if use_stress_ng and shutil.which("stress-ng"):
        procs = [subprocess.Popen([*niced, "stress-ng", "--cpu", str(n), "--quiet"])]
        label = f"stress-ng --cpu {n}"
    else:
        procs = [subprocess.Popen([*niced, sys.executable, "-c", BURNER]) for _ in range(n)]
        label = f"{n} busy processes"
    label += f" at nice {nice}" if nice else ""
    try:
        time.sleep(0.5)  # let them reach full speed
        yield label
    finally:
        for proc in procs:
            proc.terminate()
        for proc in procs:
            proc.wait(timeout=10)


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def report(label: str, run: Run, period_s: float) -> str:
    intervals = np.diff(run.ticks) * 1000 if len(run.ticks) > 1 else np.array([float("nan")])
    span = run.ticks[-1] - run.ticks[0] if len(run.ticks) > 1 else float("nan")
    rate = (len(run.ticks) - 1) / span
    late = float(np.mean(intervals > 1.1 * period_s * 1000)) * 100
    holds = "; ".join(f"{run.reasons[c]} (x{n})" for c, n in run.holds.items()) or "none"
    return (
        f"| {label} | {rate:.1f} | {statistics.median(intervals):.1f} "
        f"({_pct(list(intervals), 1):.1f}..{_pct(list(intervals), 99):.1f}), max "
        f"{max(intervals):.1f} | {late:.1f} % | {run.overruns} | "
        f"{statistics.median(run.halt_ms):.1f} / {_pct(run.halt_ms, 95):.1f} / "
        f"{max(run.halt_ms):.1f} ({len(run.halt_ms)}) | "
        f"{statistics.median(run.estop_ms):.2f} / {max(run.estop_ms):.2f} ({len(run.estop_ms)}) | "
        f"{run.missed} | {holds} |"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="per condition")
    parser.add_argument("--burners", type=int, default=os.cpu_count() or 2)
    parser.add_argument("--inference-ms", type=float, default=40.0)
    parser.add_argument("--stress-ng", action="store_true", help="load with stress-ng if found")
    args = parser.parse_args(argv)
    period = 1.0 / RoverConfig().pipeline.control_rate_hz
    print(
        f"{os.cpu_count()} cores; control period {period * 1000:.0f} ms; "
        f"{args.seconds:.0f} s per condition; inference {args.inference_ms:.0f} ms per frame\n"
    )
    print(
        "| load | ticks/s (50) | tick interval ms, median (p1..p99), max | intervals > +10 % "
        "| overruns | LiDAR halt latency ms, median / p95 / max (n) | e-stop latency ms, "
        "median / max (n) | causes without a halt | other holds (reason) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for n, nice in ((0, 0), (args.burners, 0), (args.burners, 19)):
        with burners(n, args.stress_ng, nice) as label:
            run = measure(args.seconds, args.inference_ms)
        print(report(label, run, period), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
