"""Measure the MAVLink FC driver against the simulated autopilot on each wire.

``python -m tests.measure.fc_link [--seconds S]`` prints a Markdown table: time to the
first attitude, ATTITUDE rate received (requested: fc.attitude_rate_hz), age of the
newest attitude when polled, and how long a silenced autopilot takes to be declared
lost (fc.link_timeout_s plus up to one heartbeat period). Loopback and a pty only.
"""

from __future__ import annotations

import argparse
import statistics
import time

from drivers.clock import SystemClock
from drivers.fc.mavlink_fc import MavlinkFlightController
from hal.settings import Fc
from sim_hal.fc import SimFlightController, constant_turn
from tests.support.links import SimLink, fc_driver_args

WIRES: dict[str, SimLink] = {"udp": "udpin", "tcp": "tcpin", "serial pty": "pty"}


def _wait(predicate, timeout: float) -> float | None:  # type: ignore[no-untyped-def]
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if predicate():
            return time.monotonic() - start
        time.sleep(0.002)
    return None


def measure(wire: str, seconds: float, settings: Fc) -> dict[str, float]:
    clock = SystemClock()
    sim = SimFlightController(constant_turn(clock, 0.0, 0.3), link=WIRES[wire], heartbeat_hz=1.0)
    fc = MavlinkFlightController(fc_driver_args(WIRES[wire], sim), settings, clock)
    try:
        first = _wait(lambda: fc.attitude() is not None, 10.0) or float("nan")
        start_count = fc.health.snapshot().get("attitude", 0)
        ages: list[float] = []
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            att = fc.attitude()
            if att is not None:
                ages.append(clock.now() - att.stamp)
            time.sleep(0.0037)  # not a multiple of the 20 ms message period
        rate = (fc.health.snapshot().get("attitude", 0) - start_count) / seconds
        sim.silence()
        lost = _wait(lambda: not fc.link_ok(), 10.0) or float("nan")
        return {
            "first_attitude_s": first,
            "rate_hz": rate,
            "age_median_ms": 1000 * statistics.median(ages),
            "age_max_ms": 1000 * max(ages),
            "loss_detected_s": lost,
            "bad_data": fc.health.snapshot().get("bad_data", 0),
        }
    finally:
        fc.close()
        sim.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    seconds = parser.parse_args().seconds
    settings = Fc()
    print(
        f"| wire | first attitude s | ATTITUDE Hz (asked {settings.attitude_rate_hz:g}) | "
        f"newest attitude age ms, median / max | link loss declared after s "
        f"(timeout {settings.link_timeout_s:g}, heartbeat 1 Hz) |"
    )
    print("|---|---|---|---|---|")
    for wire in WIRES:
        m = measure(wire, seconds, settings)
        print(
            f"| {wire} | {m['first_attitude_s']:.2f} | {m['rate_hz']:.1f} | "
            f"{m['age_median_ms']:.1f} / {m['age_max_ms']:.1f} | {m['loss_detected_s']:.2f} |"
        )


if __name__ == "__main__":
    main()
