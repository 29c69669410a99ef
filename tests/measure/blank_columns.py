"""Is a tile column plain in every row a wall? Counted from recordings against the LiDAR.

``python -m tests.measure.blank_columns REC.mcap ...`` pairs every perception with the
newest LiDAR scan before it and counts, over the middle column(s) scored navigable (near
row above ``--navigable``, 0.3), the frames whose near tile alone is plain (pixel std
below ``--plain``, 10) and those plain in every row, and how many of each had the LiDAR's
forward range (the supervisor's: the closest return straight ahead in the footprint's
band) under ``--close`` m (1.2). The evidence for ``blank_walls.column_std``
(docs/decision.md); the recordings' own config gives the LiDAR mount and the footprint.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hal.interfaces import DeviceHealth
from hal.perception import Perception
from hal.types import LaserScan
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.channels import RunMetadata
from rover_fw.runtime.failsafes.lidar import ScanViewer
from rover_fw.runtime.recording_reader import read_recording
from statemachine.angles import ahead_columns
from statemachine.mixer import navigability_ahead


def from_config(config: RoverConfig) -> tuple[ScanViewer, float]:
    """The supervisor's scan reader and forward band."""
    viewer = ScanViewer(
        DeviceHealth(),
        mount_yaw_rad=float(np.deg2rad(config.lidar.mount_yaw_deg)),
        min_range=config.lidar.min_range_m,
        max_range=config.lidar.max_range_m,
        min_valid_fraction=config.supervisor.lidar_min_valid_fraction,
    )
    band = config.geometry.robot_radius_m + config.supervisor.corridor_margin_m
    return viewer, band


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", nargs="+", type=Path)
    parser.add_argument("--plain", type=float, default=10.0)
    parser.add_argument("--navigable", type=float, default=0.3)
    parser.add_argument("--close", type=float, default=1.2)
    args = parser.parse_args()
    frames = 0
    counts = {"near tile plain, far not": [0, 0], "every tile plain": [0, 0]}
    for path in args.recordings:
        viewer, band = from_config(RoverConfig())
        scan: LaserScan | None = None
        for record in read_recording(path, strict=False):
            if isinstance(record, RunMetadata) and "config" in record.values:
                viewer, band = from_config(
                    RoverConfig.model_validate(json.loads(record.values["config"]))
                )
            elif isinstance(record, LaserScan):
                scan = record
            elif isinstance(record, Perception) and scan is not None:
                frames += 1
                plain = record.std[:, ahead_columns(record.cols)] < args.plain
                if navigability_ahead(record) <= args.navigable or not plain[0].all():
                    continue
                key = "every tile plain" if plain.all() else "near tile plain, far not"
                ahead = viewer.view(scan).range_ahead(band)
                counts[key][0] += 1
                counts[key][1] += int(ahead is not None and ahead < args.close)
    print(f"{frames} frames in {len(args.recordings)} recordings; middle column scored navigable:")
    for key, (n, close) in counts.items():
        share = f"{100 * close / n:.0f} %" if n else "-"
        print(f"  {key}: {n} frames, LiDAR ahead under {args.close} m in {close} ({share})")


if __name__ == "__main__":
    main()
