"""While the LiDAR kill-switch holds, no non-zero wheel command reaches the CAN bus.

The whole firmware runs against the simulated rover: real DroneCAN driver, sim ESC
node on the bus, sim FC over UDP, sim LD06 in a pty. Perception is scripted to say
"everything ahead is free" and every decision is replaced by "drive ahead", so
the rover drives straight at a box and only the supervisor stands between them.
"""

from __future__ import annotations

import threading
from dataclasses import replace
from pathlib import Path

import pytest
from support import ScriptedPerception, perception, wait_until

from hal.perception import Perception
from hal.types import Frame, MotionCommand
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.devices import DeviceSet
from rover_fw.runtime.firmware import Firmware
from rover_fw.runtime.trips import SupervisorEvent

pytestmark = pytest.mark.slow

FULL_AHEAD = MotionCommand(vx=0.6)  # straight ahead, whatever the mission decided


def all_free(frame: Frame) -> Perception:
    """Scripted perception: every tile navigable, no target, nothing familiar."""
    return perception(frame.stamp, nav=1.0, target=-1.0, std=40.0, seq=frame.seq)


def _proximity(event: SupervisorEvent, kind: str) -> bool:
    return event.check == "lidar_proximity" and event.kind == kind


def _halts(events: list[SupervisorEvent], now: float) -> list[tuple[float, float]]:
    """(trip, resume) times of the LiDAR halts; one still holding ends ``now``."""
    out: list[tuple[float, float]] = []
    start: float | None = None
    for e in events:
        if _proximity(e, "trip") and start is None:
            start = e.time
        elif _proximity(e, "resume") and start is not None:
            out.append((start, e.time))
            start = None
    if start is not None:
        out.append((start, now))
    return out


def test_no_nonzero_command_on_the_bus_while_the_lidar_halt_holds(bundled_map: Path) -> None:
    from sim_hal.rig import SimRig

    config = RoverConfig.model_validate(
        {
            "ablation": {"look_around": False},
            "gcs": {"endpoint": None},
            "recorder": {"enabled": False},
            "camera": {"width": 160, "height": 120},
        }
    )
    rig = SimRig(config, bundled_map, start=(0.0, -1.0, 1.5708), target_at=None)
    rig.world.add_prop("box", 0.0, 0.6)  # 1.6 m straight ahead
    commands: list[tuple[float, int, float]] = []
    lock = threading.Lock()

    def on_command(esc_id: int, rpm: float, _wall: float) -> None:
        with lock:  # stamped on the sim clock, the supervisor's clock
            commands.append((rig.clock.now(), esc_id, rpm))

    rig.esc.on_command = on_command

    fw_config = config.with_devices(rig.device_strings())
    rig.start()
    devices = DeviceSet.from_config(fw_config, **rig.device_context())
    fw = Firmware(fw_config, devices, ScriptedPerception(all_free), target="nothing", gcs=False)
    # the worst decision layer: it keeps asking to drive ahead, halted or not, so
    # only the supervisor stands between the rover and the box
    submit = fw.supervisor.submit
    fw.supervisor.submit = lambda cmd: submit(  # type: ignore[method-assign]
        replace(FULL_AHEAD, stamp=cmd.stamp, source_stamp=cmd.source_stamp)
    )
    try:
        fw.start()

        def halted_for_3_s() -> bool:
            trips = [e.time for e in fw.supervisor.events() if _proximity(e, "trip")]
            return bool(trips) and rig.clock.now() - trips[0] > 3.0

        wait_until(
            halted_for_3_s,
            what="3 s of sim time since the first LiDAR halt (the rover reaching the box)",
            timeout=60.0,
            interval=0.1,
            detail=lambda: f"halts so far: {_halts(fw.supervisor.events(), rig.clock.now())}",
        )
        halts = _halts(fw.supervisor.events(), rig.clock.now())
    finally:
        fw.stop()
        devices.close()
        contacts = rig.world.contact_count
        gap = rig.world.robot_pose().y
        rig.close()
    assert halts, "the rover never reached the box"
    assert any(rpm != 0 for _, _, rpm in commands), "the rover never drove"
    period = 1.0 / fw_config.esc.command_rate_hz
    in_flight = 2 * period  # a frame already on the bus when the halt was decided
    checked = 0
    for start, end in halts:
        for t, esc_id, rpm in commands:
            if start + in_flight <= t <= end:
                checked += 1
                assert rpm == 0, f"ESC {esc_id} got {rpm} rpm {t - start:.3f} s into a halt"
    assert checked > 4 * 5, "too few commands inside the halts to show anything"
    assert contacts == 0 and gap < 0.6 - 0.22  # stopped short of the box, never touched it
