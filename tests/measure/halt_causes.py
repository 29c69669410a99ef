"""What was the rover doing when the kill-switch stopped it? Counted from recordings.

``python -m tests.measure.halt_causes REC.mcap ...`` reads each LiDAR proximity trip and
the perception that came before it, and counts the trips where the most navigable near
tile was a texture-less one (std below ``--textureless``, 10 as ``sim.oracle``) scored
above ``--navigable`` (0.25): what the oracle's blank-wall error model produces; the
trips of a drive with a sideways part above ``--sideways`` m/s (the mixer's centering);
and the trips where the camera's own near tile straight ahead scored at most ``--blocked``
(-0.6: an obstacle the camera saw, driven into), with the state each came in.
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np

from hal.perception import Perception
from rover_fw.runtime.channels import StateTransition
from rover_fw.runtime.recording_reader import read_recording
from rover_fw.runtime.report import PROXIMITY_CHECK
from rover_fw.runtime.trips import EventKind, SupervisorEvent
from statemachine.mixer import navigability_ahead


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", nargs="+", type=Path)
    parser.add_argument("--textureless", type=float, default=10.0)
    parser.add_argument("--navigable", type=float, default=0.25)
    parser.add_argument("--sideways", type=float, default=0.1)
    parser.add_argument("--blocked", type=float, default=-0.6)
    args = parser.parse_args()
    trips = blank = sideways = 0
    seen_ahead: Counter[str] = Counter()
    for path in args.recordings:
        last: Perception | None = None
        state = "?"
        for record in read_recording(path, strict=False):
            if isinstance(record, StateTransition):
                state = record.dest
            elif isinstance(record, Perception):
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
                if navigability_ahead(last) <= args.blocked:
                    seen_ahead[state] += 1
    by_state = ", ".join(f"{n} in {s}" for s, n in seen_ahead.most_common()) or "none"
    print(
        f"{trips} kill-switch trips in {len(args.recordings)} recordings; the most navigable "
        f"near tile texture-less and scored navigable: {blank}; driving sideways: {sideways}; "
        f"the near tile straight ahead at most {args.blocked}: {sum(seen_ahead.values())} "
        f"({by_state})"
    )


if __name__ == "__main__":
    main()
