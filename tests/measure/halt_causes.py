"""What was the rover doing when the kill-switch stopped it? Counted from recordings.

``python -m tests.measure.halt_causes REC.mcap ...`` reads each LiDAR proximity trip and
the perception that came before it, and counts the trips where the most navigable near
tile was a texture-less one (std below ``--textureless``, 10 as ``sim.oracle``) scored
above ``--navigable`` (0.25): what the oracle's blank-wall error model produces; and the
trips of a drive with a sideways part above ``--sideways`` m/s (the mixer's centering).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hal.perception import Perception
from rover_fw.runtime.recording_reader import read_recording
from rover_fw.runtime.report import PROXIMITY_CHECK
from rover_fw.runtime.trips import EventKind, SupervisorEvent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", nargs="+", type=Path)
    parser.add_argument("--textureless", type=float, default=10.0)
    parser.add_argument("--navigable", type=float, default=0.25)
    parser.add_argument("--sideways", type=float, default=0.1)
    args = parser.parse_args()
    trips = blank = sideways = 0
    for path in args.recordings:
        last: Perception | None = None
        for record in read_recording(path, strict=False):
            if isinstance(record, Perception):
                last = record
            elif (
                isinstance(record, SupervisorEvent)
                and record.check == PROXIMITY_CHECK
                and record.kind is EventKind.TRIP
                and last is not None
            ):
                trips += 1
                best = int(np.argmax(last.navigability[0]))
                if (
                    last.std[0, best] < args.textureless
                    and last.navigability[0, best] > args.navigable
                ):
                    blank += 1
                if abs(float(record.details.get("vy", 0.0))) > args.sideways:
                    sideways += 1
    print(
        f"{trips} kill-switch trips in {len(args.recordings)} recordings; the most navigable "
        f"near tile texture-less and scored navigable: {blank}; driving sideways: {sideways}"
    )


if __name__ == "__main__":
    main()
