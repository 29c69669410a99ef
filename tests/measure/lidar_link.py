"""Measure the LiDAR driver against the simulated scanners on a pty.

``python -m tests.measure.lidar_link [--seconds S]`` prints a Markdown table per model,
clean and with every 23rd packet corrupted and junk before every 17th: revolutions
per second, samples per revolution, packets decoded / sent intact, corrupt packets
counted / injected, and the largest range error against the scene.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from drivers.lidar.lds2d_lidar import Lds2dLidar
from hal.settings import LidarSettings
from sim_hal.lidar import PtyLidar


def scene(angles: np.ndarray) -> np.ndarray:
    """A 3 m x 2 m room around the sensor, offset 0.5 m to the left."""
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, 2.0 / c, np.where(c < 0, -1.0 / c, np.inf))
        ty = np.where(s > 0, 1.5 / s, np.where(s < 0, -0.5 / s, np.inf))
    return np.minimum(tx, ty)


def measure(model: str, seconds: float, garbled: bool) -> dict[str, float]:
    with PtyLidar(model, scene, held=True) as emu:
        lidar = Lds2dLidar(model, emu.port, settings=LidarSettings())
        try:
            if garbled:
                emu.garble(corrupt_every=23, garbage_every=17)
            emu.hold(False)
            stamps, errors, points = [], [], []
            last = None
            t0 = time.monotonic()
            while time.monotonic() - t0 < seconds:
                scan = lidar.scan()
                if scan is not None and scan is not last:
                    last = scan
                    stamps.append(scan.stamp)
                    hit = np.isfinite(scan.ranges)
                    errors.append(float(np.max(np.abs(scan.ranges[hit] - scene(scan.angles[hit])))))
                    points.append(len(scan.angles))
                time.sleep(0.005)
            emu.hold()
            time.sleep(0.3)  # let the reader drain the pty
            snap = lidar.health.snapshot()
        finally:
            lidar.close()
        return {
            "scans_hz": (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 1 else 0.0,
            "points": float(np.median(points)) if points else math.nan,
            "decoded": snap.get("packets", 0) / max(1, emu.packets),
            "corrupt_counted": snap.get("corrupt_packets", 0),
            "corrupt_sent": emu.corrupted,
            "max_err_mm": 1000 * max(errors) if errors else math.nan,
            "samples": emu.samples,
        }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    seconds = parser.parse_args().seconds
    print(
        "| model | stream | revolutions/s | samples per scan (sent) | packets decoded / "
        "intact sent | corrupt counted / injected | max range error mm |"
    )
    print("|---|---|---|---|---|---|---|")
    for model in ("LD06", "RPLIDAR_A1"):
        for garbled in (False, True):
            m = measure(model, seconds, garbled)
            print(
                f"| {model} | {'garbled' if garbled else 'clean'} | {m['scans_hz']:.1f} | "
                f"{m['points']:.0f} ({m['samples']}) | {m['decoded']:.3f} | "
                f"{m['corrupt_counted']} / {m['corrupt_sent']} | {m['max_err_mm']:.2f} |"
            )


if __name__ == "__main__":
    main()
