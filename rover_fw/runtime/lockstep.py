"""Lockstep: the firmware without its threads, stepped in turn with a simulated world.

The same :class:`~rover_fw.runtime.firmware.Firmware` (mission, supervisor and its
checks, perception source, recorder) runs on one thread and one simulated clock: per
world step the newest camera frame goes through the four pipeline stages, and at each
control period the control tick and then the supervisor tick run, as their threads do
at ``pipeline.control_rate_hz``. Nothing races, so the same seed gives the same mission;
perception takes no simulated time beyond the sim camera's ``sim.camera_latency_s`` (the
wire-level mode's decision delay is the host's on top of it).
Used by ``rover-fw sim --lockstep`` and ``rover-fw eval --lockstep`` (docs/sim.md).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

from rover_fw.runtime.firmware import Firmware

_EPSILON_S = 1e-9
PROGRESS_EVERY_S = 0.5  # wall seconds between progress calls


class Stepper(Protocol):
    """The simulated world's side: one step of ``sim.time_step_s`` per call."""

    def step(self) -> float: ...


def run_lockstep(
    fw: Firmware,
    world: Stepper,
    *,
    timeout_s: float,
    progress: Callable[[Firmware], None] | None = None,
) -> bool:
    """Run ``fw`` (not started) against ``world`` until the mission ends or ``timeout_s``
    wall seconds pass; True if it ended. The mission's own limits end it in simulated time.
    """
    period = 1.0 / fw.config.pipeline.control_rate_hz
    camera = fw.devices.camera
    fw.start(threads=False)
    next_control = fw.clock.now()
    deadline = time.monotonic() + timeout_s
    next_progress = time.monotonic()
    while not fw.finished.is_set():
        frame = camera.read(0.0)
        if frame is not None:
            fw.count_frame(frame)
            fw.process_frame(frame)
        if fw.clock.now() + _EPSILON_S >= next_control:
            next_control += period
            fw.control_tick()
            fw.supervisor.tick()
        if fw.finished.is_set():
            break
        world.step()
        wall = time.monotonic()
        if progress is not None and wall >= next_progress:
            next_progress = wall + PROGRESS_EVERY_S
            progress(fw)
        if wall > deadline:
            return False
    if progress is not None:
        progress(fw)
    return True
