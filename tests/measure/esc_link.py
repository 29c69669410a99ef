"""Measure the ESC layer on this machine: ``python -m tests.measure.esc_link [--candump LOG]``.

For each protocol, on an in-process virtual bus against the sim node: the
command interval the node sees (median and 5th/95th percentile, against
``esc.command_rate_hz``), the age of the telemetry the driver hands out, and, with
a candump log, how fast the driver rejects foreign frames replayed at full speed.
Prints a Markdown table. Numbers, not pass/fail: the tests assert behaviour only.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import can
import numpy as np

from drivers.esc.can_link import bus_opener
from drivers.esc.candump import read_candump
from rover_fw.config.schema import RoverConfig
from sim_hal.esc.motor import MotorParams
from sim_hal.esc.node import SimEscParams
from tests.support.esc_bench import EscBench, Protocol
from tests.support.polling import wait_until

THROTTLE = (0.1, 0.2, -0.1, 0.05)


def measure(protocol: Protocol, seconds: float, candump: Path | None) -> dict[str, float]:
    config = RoverConfig()
    params = SimEscParams.from_config(config, motor=MotorParams(time_constant_s=0.05))
    channel = f"measure-{protocol}"
    result: dict[str, float] = {}
    with EscBench(protocol, bus_opener("virtual", channel), config, params) as bench:
        bench.drive(THROTTLE)
        wait_until(lambda: all(bench.driver.telemetry()), what="telemetry from all ESCs")
        ages: list[float] = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            now = bench.driver.clock.now()
            ages += [now - t.stamp for t in bench.driver.telemetry() if t is not None]
            time.sleep(0.013)
        stamps = [t for t in bench.node.command_times(config.esc.wheel_ids[0]) if t < end]
        intervals = np.diff(stamps[-int(seconds * config.esc.command_rate_hz) :]) * 1000.0
        result |= {
            "interval_median_ms": float(np.median(intervals)),
            "interval_p5_ms": float(np.percentile(intervals, 5)),
            "interval_p95_ms": float(np.percentile(intervals, 95)),
            "age_median_ms": 1000.0 * statistics.median(ages),
            "age_max_ms": 1000.0 * max(ages),
        }
        if candump is not None:
            frames = list(read_candump(candump))
            counter = "foreign_frame" if protocol == "dronecan" else "not_extended"
            with can.Bus(interface="virtual", channel=channel) as noise:
                start = time.perf_counter()
                for frame in frames:
                    noise.send(frame)
                wait_until(
                    lambda: bench.driver.health.snapshot().get(counter, 0) >= len(frames),
                    what="every replayed frame rejected",
                    timeout=60.0,
                )
                result["reject_frames_per_s"] = len(frames) / (time.perf_counter() - start)
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.measure.esc_link", description=__doc__)
    parser.add_argument("--seconds", type=float, default=5.0, help="sampling time per protocol")
    parser.add_argument("--candump", type=Path, help="a candump log to replay (plain or -L)")
    args = parser.parse_args(argv)
    if not 0 < args.seconds <= 120:
        print("--seconds must be in (0, 120]", file=sys.stderr)
        return 2
    rate = RoverConfig().esc.command_rate_hz
    print(f"| protocol | command interval ms, median (p5..p95), configured {1000 / rate:.1f} "
          "| telemetry age ms, median / max | foreign frames rejected per s |")  # fmt: skip
    print("|---|---|---|---|")
    for protocol in ("dronecan", "vesc"):
        r = measure(protocol, args.seconds, args.candump)
        reject = f"{r['reject_frames_per_s']:.0f}" if "reject_frames_per_s" in r else "-"
        print(
            f"| {protocol} | {r['interval_median_ms']:.2f} ({r['interval_p5_ms']:.2f}.."
            f"{r['interval_p95_ms']:.2f}) | {r['age_median_ms']:.1f} / {r['age_max_ms']:.1f} "
            f"| {reject} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
