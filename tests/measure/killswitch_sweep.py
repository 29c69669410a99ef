"""The contact sweep of docs/safety.md ("Contacts"): the kill-switch in 202 lockstep scenarios.

``python -m tests.measure.killswitch_sweep`` drives the real supervisor on the simulated
rover (:mod:`tests.support.killswitch`) past posts and wall ends inside turns (forward and
sideways), along and into walls, and turning in corners, and prints per family the
trials, contacts, contact episodes by cause and LiDAR halts (about 2 minutes).
"""

from __future__ import annotations

import collections
import logging
import math
from collections.abc import Iterator

from hal.types import MotionCommand
from sim_hal.world.world import World

from ..support.killswitch import KillSwitchRig, on_turn

X0, Y0 = -1.0, -1.0
POST = 0.05
Prop = tuple[float, float, float, float]  # x, y, size x, size y
Trial = tuple[str, tuple[float, float, float], list[Prop], MotionCommand]


def turns() -> Iterator[Trial]:
    """A post on, 10 cm inside or outside the arc of a turn, and a wall ending there."""
    for speed, rate in ((1.0, 1.5), (1.0, 1.0), (0.6, 1.5), (1.4, 1.5), (1.4, 0.8)):
        for turned in (60.0, 90.0, 120.0, 150.0):
            for inset in (0.0, 0.1, -0.1):
                px, py = on_turn(speed, rate, turned, inset)
                post = [(X0 + px, Y0 + py, POST, POST)]
                forward = MotionCommand(vx=speed, yaw_rate=rate)
                yield "post inside a forward turn", (X0, Y0, 0.0), post, forward
                sideways = MotionCommand(vy=-speed, yaw_rate=rate)  # right side leading
                yield "post inside a sideways turn", (X0, Y0, math.pi / 2), post, sideways
                # a 1 m wall pointing away from the turn's centre, its end where the post was
                ux, uy = px, py - speed / rate
                n = math.hypot(ux, uy)
                along_x = abs(ux) > abs(uy)
                size = (1.0, POST) if along_x else (POST, 1.0)
                wall = [(X0 + px + 0.5 * ux / n, Y0 + py + 0.5 * uy / n, *size)]
                yield "wall end inside a forward turn", (X0, Y0, 0.0), wall, forward


def walls() -> Iterator[Trial]:
    """Slides along the north wall (y = 3) with a pull towards it, sideways drives into it,
    turns in place in a corner and next to a post."""
    for gap in (0.3, 0.35, 0.45):
        for pull in (0.1, 0.3, 0.5):
            yield "slide along a wall", (X0, 3.0 - gap, 0.0), [], MotionCommand(vx=1.0, vy=pull)
            into = MotionCommand(vy=2 * pull)
            yield "sideways into a wall", (X0, 2.5 - gap, 0.0), [], into
    for rate in (0.8, 1.5):
        yield "rotate in a corner", (2.74, 2.74, 0.0), [], MotionCommand(yaw_rate=rate)
        post = [(0.26, 0.0, POST, POST)]
        yield "rotate next to a post", (0.0, 0.0, 0.0), post, MotionCommand(yaw_rate=rate)


def main() -> None:
    logging.disable(logging.WARNING)  # every scenario's start-up holds and halts
    totals: collections.Counter[tuple[str, str]] = collections.Counter()
    for family, pose, props, command in (*turns(), *walls()):
        with World.open_floor((6.0, 6.0), backend="tiny") as world:
            world.set_robot_pose(*pose)
            for x, y, sx, sy in props:
                world.add_prop("box", x, y, size=(sx, sy, 1.0))
            rig = KillSwitchRig(world)
            totals[family, "trials"] += 1
            totals[family, "contacts"] += rig.drive(command, 3.0)
            totals[family, "halts"] += rig.halts
            for episode in rig.episodes():
                totals[family, f"episode: {episode.cause}"] += 1
    for family in dict.fromkeys(f for f, _ in totals):
        counts = {k: v for (f, k), v in totals.items() if f == family}
        print(f"{family}: " + ", ".join(f"{k} {v}" for k, v in counts.items()))


if __name__ == "__main__":
    main()
