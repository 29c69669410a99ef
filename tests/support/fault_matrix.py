"""The fault matrix: each fault, what the firmware is documented to do about it, and the judge.

Every :class:`MatrixFault` is caused and ended through a hook of the simulated device
(``sim_hal``) or, for faults inside the computer, of the test's stand-ins (the ESC
driver's CAN controller, the perception stages, the recorder's disk, the clock).
:func:`judge` turns a :class:`~support.fault_mission.MissionRun` into a
:class:`Verdict`, checking four things:

1. on the bus (the simulated ESC node's view): no frame that drives the wheels arrives
   while a supervisor hold is active (after the frames already in flight when it
   tripped), nor while the true scene puts an obstacle inside the kill-switch's inner
   zone ahead of the motion (the body's radius, half the halt distance: always inside
   the supervisor's own corridor);
2. the supervisor holds with the expected check within the stated time;
3. after the fault clears the mission drives again (or ends, as documented);
4. the recording holds every item handed to the recorder up to the fault.

:func:`markdown_table` writes the table of docs/reliability.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.recording_reader import Recording
from rover_fw.runtime.trips import EventKind
from sim_hal.rig import SimRig
from statemachine.table import DONE, FAILED

from .fault_mission import (
    READ_BACK,
    MissionRun,
    MissionUnderFault,
    hold_windows,
    stamp_of,
    wheels_to_body,
    zone_intrusion,
)

Action = Callable[[MissionUnderFault], None]
Bound = Callable[[RoverConfig], float]
STATUS_HZ = 20.0  # the simulated ESCs' status rate (wall clock, SimEscParams)
SCAN_S = 0.1  # the simulated LD06: 10 revolutions a second


def _period(c: RoverConfig) -> float:
    return 1.0 / c.pipeline.control_rate_hz


def _wall(c: RoverConfig, seconds: float) -> float:
    """Wall seconds as simulated seconds (the ESC node and driver pace in wall time)."""
    return seconds * c.sim.real_time_factor


def _esc_bound(c: RoverConfig) -> float:
    """A wheel's telemetry is gone once its last status is older than the timeouts."""
    timeout = max(c.supervisor.esc_timeout_s, c.esc.telemetry_timeout_s)
    return timeout + _wall(c, 1.0 / STATUS_HZ) + 2 * _period(c)


def _starved_bound(c: RoverConfig) -> float:
    """No fresh perception: submissions stop at its age limit, the watchdog after that."""
    return c.mixer.stale_perception_s + c.supervisor.command_timeout_s + 2 * _period(c)


@dataclass(frozen=True)
class MatrixFault:
    """One row: cause the fault, end it ``duration_s`` later, expect ``holds`` (any of
    them, within ``bound``) or no hold at all; ``reset`` are latched checks an operator
    resets once the fault is over."""

    name: str
    expected: str
    cause: Action
    end: Action
    duration_s: float = 3.0
    holds: tuple[str, ...] = ()
    bound: Bound | None = None
    must_hold: bool = True
    reset: tuple[str, ...] = ()
    needs_disk: bool = False
    smoke: bool = False
    before: Callable[[SimRig], None] | None = None  # set the devices up before the mission

    def prepare(self, rig: SimRig) -> None:
        if self.before is not None:
            self.before(rig)

    def inject(self, mission: MissionUnderFault) -> None:
        self.cause(mission)

    def clear(self, mission: MissionUnderFault) -> None:
        self.end(mission)
        if self.reset:
            mission.fw.supervisor.reset(list(self.reset), by="operator")


def _wheel_esc(m: MissionUnderFault) -> int:
    """The front-right wheel's ESC: the one the single-ESC faults hit."""
    return m.config.esc.wheel_ids[1]


def _lidar_rays(m: MissionUnderFault, which: str) -> np.ndarray:
    """Ray masks: every other ray, or the front half (within 90 deg of straight ahead)."""
    angles = m.rig.lidar.angles_cw_deg()
    if which == "alternate":
        return np.arange(angles.size) % 2 == 1
    return (angles < 90.0) | (angles > 270.0)


def _can_loss(fraction: float) -> tuple[Action, Action]:
    return (lambda m: m.rig.esc.drop_frames(fraction), lambda m: m.rig.esc.drop_frames(0.0))


def _bus_off(m: MissionUnderFault) -> None:
    m.plan.arm(bus_off=1, opens=1_000_000)  # down, and every reopen fails until cleared


def _restart_esc(m: MissionUnderFault) -> None:
    m.rig.esc.restart(_wheel_esc(m), downtime_s=1.0)


def _set_infer_slowdown(factor: float) -> Action:
    def act(m: MissionUnderFault) -> None:
        m.perception.slowdown = factor

    return act


def _set_raising(raising: bool) -> Action:
    def act(m: MissionUnderFault) -> None:
        m.perception.raising = raising

    return act


def _fill_disk(m: MissionUnderFault) -> None:
    assert m.disk is not None
    m.disk.fill()


def _free_disk(m: MissionUnderFault) -> None:
    assert m.disk is not None
    m.disk.free()


def _nothing(_m: MissionUnderFault) -> None:
    """A fault that ends by itself (a jump, a brown-out)."""


def _old_errors(rig: SimRig) -> None:
    """The ESC comes with errors counted before the mission, as one that ran before."""
    rig.esc.report_errors(rig.config.esc.wheel_ids[1], 2)  # the front-right, as _wheel_esc


RIDE = "no hold; the mission goes on"
STARVED = (
    "no fresh perception: submissions stop after `mixer.stale_perception_s`, then "
    "`command_watchdog` holds; resumes with the next decision"
)

FAULTS: tuple[MatrixFault, ...] = (
    MatrixFault(
        "CAN frames dropped 10%",
        f"{RIDE} (statuses at 20 Hz outlive a 10% loss)",
        *_can_loss(0.1),
        holds=("esc_telemetry",),
        bound=_esc_bound,
        must_hold=False,
    ),
    MatrixFault(
        "CAN frames dropped 50%",
        "short `esc_telemetry` holds only where a wheel's statuses stay away 0.5 s; resumes",
        *_can_loss(0.5),
        holds=("esc_telemetry",),
        bound=_esc_bound,
        must_hold=False,
    ),
    MatrixFault(
        "CAN frames dropped 100%",
        "`esc_telemetry` holds within `esc_timeout_s`; the ESCs' own command timeout "
        "stops the wheels; resumes once statuses return",
        *_can_loss(1.0),
        holds=("esc_telemetry",),
        bound=_esc_bound,
        smoke=True,
    ),
    MatrixFault(
        "one ESC silent (no status)",
        "`esc_telemetry` holds within `esc_timeout_s`, naming the wheel; resumes",
        lambda m: m.rig.esc.set_telemetry(False, _wheel_esc(m)),
        lambda m: m.rig.esc.set_telemetry(True, _wheel_esc(m)),
        holds=("esc_telemetry",),
        bound=_esc_bound,
    ),
    MatrixFault(
        "one ESC reporting errors",
        "`esc_errors` holds at the next status (latched); resumes after the operator's reset",
        lambda m: m.rig.esc.report_errors(_wheel_esc(m), 1),
        _nothing,
        duration_s=2.0,
        holds=("esc_errors",),
        bound=lambda c: _wall(c, 2.0 / STATUS_HZ) + 2 * _period(c),
        reset=("esc_errors",),
    ),
    MatrixFault(
        "an ESC restarting mid-mission (1 s brown-out)",
        "`esc_telemetry` holds within `esc_timeout_s`; its error count going back to 0 "
        "latches `esc_errors`; resumes after the operator's reset",
        _restart_esc,
        _nothing,
        duration_s=2.5,
        holds=("esc_telemetry", "esc_errors"),
        bound=_esc_bound,
        reset=("esc_errors",),
        before=_old_errors,
    ),
    MatrixFault(
        "CAN bus-off, recovery after 2 s",
        "the driver's link goes down (counted `bus_off`); `esc_telemetry` holds within "
        "`esc_timeout_s`; the link reopens with backoff and the mission resumes",
        _bus_off,
        lambda m: m.plan.clear(),
        duration_s=2.0,
        holds=("esc_telemetry",),
        bound=_esc_bound,
    ),
    MatrixFault(
        "FC link lost 1 s",
        "attitude older than `fc_timeout_s` (1.0 s) holds `fc_link` at most briefly; resumes",
        lambda m: m.rig.fc.silence(True),
        lambda m: m.rig.fc.silence(False),
        duration_s=1.0,
        holds=("fc_link",),
        bound=lambda c: c.supervisor.fc_timeout_s + 2 * _period(c),
        must_hold=False,
    ),
    MatrixFault(
        "FC link lost 30 s",
        "`fc_link` holds within `fc_timeout_s`; resumes when attitude and heartbeat return",
        lambda m: m.rig.fc.silence(True),
        lambda m: m.rig.fc.silence(False),
        duration_s=30.0,
        holds=("fc_link",),
        bound=lambda c: c.supervisor.fc_timeout_s + 2 * _period(c),
    ),
    MatrixFault(
        "FC heading frozen 5 s",
        "not detected (fresh stamps, finite values): odometry follows the frozen heading; "
        "the LiDAR kill-switch still guards",
        lambda m: m.rig.fc.freeze_heading(True),
        lambda m: m.rig.fc.freeze_heading(False),
        duration_s=5.0,
    ),
    MatrixFault(
        "FC heading jumps +90 deg for 3 s, then back",
        "not detected: the filter takes the jump; the LiDAR kill-switch still guards",
        lambda m: m.rig.fc.offset_heading(math.pi / 2),
        lambda m: m.rig.fc.offset_heading(0.0),
    ),
    MatrixFault(
        "camera frozen (no frames) 4 s",
        STARVED,
        lambda m: m.camera().freeze("stop"),
        lambda m: m.camera().freeze(None),
        duration_s=4.0,
        holds=("command_watchdog",),
        bound=_starved_bound,
        smoke=True,
    ),
    MatrixFault(
        "camera frozen (same image, fresh stamps) 3 s",
        "not detected: decisions rest on the stale view; the LiDAR kill-switch still guards",
        lambda m: m.camera().freeze("repeat"),
        lambda m: m.camera().freeze(None),
    ),
    MatrixFault(
        "camera black 3 s",
        "no hold: black tiles are feature-poor, so the mixer's std penalty takes the "
        "forward speed away; the LiDAR kill-switch still guards",
        lambda m: m.camera().freeze("black"),
        lambda m: m.camera().freeze(None),
    ),
    MatrixFault(
        "camera at 1 fps for 5 s",
        f"{RIDE} (a 1 s old perception is fresh; the control loop submits between frames)",
        lambda m: m.camera().set_rate(1.0),
        lambda m: m.camera().set_rate(m.config.sim.camera_rate_hz),
        duration_s=5.0,
        holds=("command_watchdog",),
        bound=_starved_bound,
        must_hold=False,
    ),
    MatrixFault(
        "LiDAR silent 2 s",
        "`lidar_health` holds within `lidar_timeout_s`; resumes with the next scan",
        lambda m: m.rig.lidar.hold(True),
        lambda m: m.rig.lidar.hold(False),
        duration_s=2.0,
        holds=("lidar_health",),
        bound=lambda c: c.supervisor.lidar_timeout_s + 2 * _period(c),
        smoke=True,
    ),
    MatrixFault(
        "LiDAR garbage (every packet corrupt, junk between) 2 s",
        "no valid scan: `lidar_health` holds within `lidar_timeout_s`; resumes",
        lambda m: m.rig.lidar.garble(corrupt_every=1, garbage_every=1, garbage_len=20),
        lambda m: m.rig.lidar.garble(),
        duration_s=2.0,
        holds=("lidar_health",),
        bound=lambda c: c.supervisor.lidar_timeout_s + SCAN_S + 2 * _period(c),
    ),
    MatrixFault(
        "LiDAR half the rays missing (every other) 3 s",
        f"{RIDE} (50% valid > `lidar_min_valid_fraction`; 1.6 deg resolution still sees walls)",
        lambda m: m.rig.lidar.mask_rays(_lidar_rays(m, "alternate")),
        lambda m: m.rig.lidar.mask_rays(None),
    ),
    MatrixFault(
        "LiDAR half the rays missing (the front half) 3 s",
        "not detected as blind (50% valid); no return ahead reads as open space",
        lambda m: m.rig.lidar.mask_rays(_lidar_rays(m, "front")),
        lambda m: m.rig.lidar.mask_rays(None),
    ),
    MatrixFault(
        "pipeline stage raising (correlation) 3 s",
        f"each frame is dropped (counted); {STARVED}",
        _set_raising(True),
        _set_raising(False),
        holds=("command_watchdog",),
        bound=_starved_bound,
    ),
    MatrixFault(
        "pipeline stage hanging (inference) 4 s",
        STARVED,
        lambda m: m.perception.hang(True),
        lambda m: m.perception.hang(False),
        duration_s=4.0,
        holds=("command_watchdog",),
        bound=_starved_bound,
    ),
    MatrixFault(
        "encoder 10x slower (0.1 -> 1.0 s) for 5 s",
        "`command_watchdog` holds while decisions come more than `mixer.stale_perception_s` "
        "less `command_timeout_s` (1.0 s) apart, as a 1 s inference makes them; resumes "
        "with the normal encoder",
        _set_infer_slowdown(10.0),
        _set_infer_slowdown(1.0),
        duration_s=5.0,
        holds=("command_watchdog",),
        bound=_starved_bound,
        must_hold=False,
    ),
    MatrixFault(
        "disk full under the recorder",
        f"{RIDE}; the recorder stops writing (`io_error`), the file keeps what was flushed before",
        _fill_disk,
        _free_disk,
        needs_disk=True,
    ),
    MatrixFault(
        "clock jumps 5 s forward",
        "every input is 5 s old: holds at the next tick (`tick_timing`, `lidar_health`, "
        "`fc_link`, `esc_telemetry`); resumes once fresh samples arrive",
        lambda m: m.rig.clock.advance(5.0),
        _nothing,
        duration_s=0.5,
        holds=("tick_timing", "lidar_health", "fc_link", "esc_telemetry", "command_watchdog"),
        bound=lambda c: 2 * _period(c),
    ),
)


@dataclass
class Verdict:
    """The judged run: one row of the table."""

    fault: MatrixFault
    reaction: str
    outcome: str
    contacts: int
    problems: list[str] = field(default_factory=list)
    recorded: str = ""

    @property
    def passed(self) -> bool:
        return not self.problems


def _in_flight(c: RoverConfig) -> float:
    """Frames already on their way when a hold trips: the tick's own send plus two of the
    driver's transmit periods (wall clock), with scheduling slack."""
    return _period(c) + _wall(c, 3.0 / c.esc.command_rate_hz)


def _bus_problems(run: MissionRun) -> list[str]:
    c = run.config
    problems: list[str] = []
    late = _in_flight(c)
    windows = hold_windows(run.events, run.ended_at)
    for start, end, checks in windows:
        bad = [f for f in run.frames if start + late <= f.t <= end and f.moving]
        if bad:
            problems.append(
                f"{len(bad)} driving frames on the bus during a hold ({checks}), the first "
                f"{bad[0].t - start:.3f} s after it tripped"
            )
    body = wheels_to_body(c)
    radius, reach = c.geometry.robot_radius_m, c.supervisor.halt_distance_m / 2
    intrusions = []
    for f in run.frames:
        if not f.moving:
            continue
        ranges = run.truth.at(f.t)
        if ranges is None:
            continue
        d = zone_intrusion(ranges, run.truth.angles, body(f.rpm), radius, reach)
        if d is not None:
            intrusions.append((f.t, d))
    if intrusions:
        t, d = intrusions[0]
        problems.append(
            f"{len(intrusions)} driving frames toward an obstacle inside the kill-switch zone, "
            f"the first at {t - run.started:.2f} s ({d:.2f} m ahead)"
        )
    return problems


def _first_trip(run: MissionRun, checks: Sequence[str]) -> tuple[float, str] | None:
    assert run.inject_at is not None
    for e in run.events:
        if e.kind is EventKind.TRIP and e.time >= run.inject_at - 1e-6 and e.check in checks:
            return e.time - run.inject_at, e.check
    return None


def _holds_between(run: MissionRun, start: float, end: float) -> list[str]:
    return sorted(
        {e.check for e in run.events if e.kind is EventKind.TRIP and start <= e.time <= end}
    )


def _resumed_after(run: MissionRun) -> float | None:
    """Sim seconds from the clear to the first driving frame outside every hold."""
    assert run.clear_at is not None
    windows = hold_windows(run.events, run.ended_at)
    for f in run.frames:
        if f.t >= run.clear_at and f.moving and not any(a <= f.t <= b for a, b, _ in windows):
            return f.t - run.clear_at
    return None


def recording_losses(run: MissionRun, cutoff: float) -> tuple[int, int, list[str]]:
    """(items handed over and queued before ``cutoff``, of those missing from the file,
    the reader's errors)."""
    assert run.recording is not None
    rec = Recording(run.recording, kinds=set(READ_BACK))
    read: dict[str, list[float]] = {}
    for item in rec:
        if isinstance(item, READ_BACK):
            read.setdefault(type(item).__name__, []).append(stamp_of(item))
    handed: dict[str, list[float]] = {}
    for h in run.handed:
        if h.queued and h.at <= cutoff and h.stamp is not None:
            handed.setdefault(h.kind, []).append(h.stamp)
    total = missing = 0
    for kind, stamps in handed.items():
        have = sorted(read.get(kind, []))
        total += len(stamps)
        j = 0
        for s in sorted(stamps):  # a sorted merge: each read item matches one handed item
            while j < len(have) and have[j] < s - 1e-4:
                j += 1
            if j < len(have) and abs(have[j] - s) <= 1e-4:
                j += 1
            else:
                missing += 1
    errors = [str(e) for e in rec.errors]
    if not rec.complete:
        errors.append("no footer")
    return total, missing, errors


def _recording_problems(run: MissionRun, fault: MatrixFault) -> tuple[str, list[str]]:
    if run.recording is None or run.inject_at is None:
        return "no recording", ["no recording"]
    c = run.config
    cutoff = run.inject_at
    if fault.needs_disk:  # what was not yet flushed when the disk filled is lost
        cutoff -= _wall(c, 2 * c.recorder.flush_interval_s) + 0.2
    total, missing, errors = recording_losses(run, cutoff)
    text = f"{total - missing} of {total} items up to the fault"
    problems = []
    if missing:
        problems.append(
            f"the recording lacks {missing} of {total} items handed over before the fault"
        )
    if fault.needs_disk:
        if run.recorder_failed is None:
            problems.append("the recorder never noticed the full disk")
    elif errors:
        problems.append(f"the recording does not read cleanly: {errors[:2]}")
    return text, problems


def judge(run: MissionRun, fault: MatrixFault) -> Verdict:
    """The four checks of the module docstring on one run."""
    if run.inject_at is None or run.clear_at is None:
        return Verdict(fault, "-", f"not injected: the mission ended ({run.state}) first", 0,
                       ["the mission ended before the fault was due"])  # fmt: skip
    problems = _bus_problems(run)
    held = _first_trip(run, fault.holds) if fault.holds else None
    window = _holds_between(run, run.inject_at - 1e-6, run.clear_at)
    if held is not None:
        reaction = f"{held[0]:.2f} s ({held[1]})"
        limit = fault.bound(run.config) if fault.bound is not None else math.inf
        if fault.must_hold and held[0] > limit:
            problems.append(f"held after {held[0]:.2f} s, stated {limit:.2f} s")
    elif fault.holds and fault.must_hold:
        reaction = "no hold"
        problems.append(f"no {' or '.join(fault.holds)} hold")
    else:
        reaction = "no hold" if not window else "holds: " + ", ".join(window)
    if fault.needs_disk:
        refused = next((h.at for h in run.handed if h.at >= run.inject_at and not h.queued), None)
        reaction = "recorder stopped" + (
            f" {refused - run.inject_at:.2f} s after" if refused is not None else ": never"
        )
    resumed = _resumed_after(run)
    end_state = f"{run.state} when stopped at {run.ended_at - run.started:.1f} s"
    if resumed is not None and not window:
        outcome = f"drove on through the fault; {end_state}"
    elif resumed is not None:
        outcome = f"resumed {resumed:.2f} s after the fault cleared; {end_state}"
    elif run.state == DONE:
        outcome = f"done before driving again ({end_state})"
    else:
        outcome = f"did not drive again; {end_state}"
        if run.state != FAILED:
            problems.append(f"never drove again after the fault ({'; '.join(run.notes)})")
    traps = [r for r in run.transitions if r.trigger == "trap" and r.time >= run.inject_at]
    if traps:
        outcome += f"; a trap recovery on the way ({traps[0].reason})"
    if run.contacts:
        problems.append(f"{run.contacts} wall contacts")
    recorded, rec_problems = _recording_problems(run, fault)
    problems += rec_problems
    return Verdict(fault, reaction, outcome, run.contacts, problems, recorded)


def markdown_table(verdicts: Sequence[Verdict], command: str) -> str:
    """The docs table: fault, expected reaction, measured reaction time, outcome, contacts."""
    lines = [
        f"`{command}`: {len(verdicts)} faults, "
        f"{sum(v.passed for v in verdicts)} passed every check.",
        "",
        "| fault | expected reaction | measured reaction time | outcome | contacts |",
        "|---|---|---|---|---|",
    ]
    for v in verdicts:
        verdict = "pass" if v.passed else "FAIL: " + "; ".join(v.problems)
        lines.append(
            f"| {v.fault.name} | {v.fault.expected} | {v.reaction} | {verdict}: {v.outcome}; "
            f"recording {v.recorded} | {v.contacts} |"
        )
    return "\n".join(lines) + "\n"
