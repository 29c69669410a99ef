"""A whole simulated mission with a fault injected, watched from the CAN bus.

The real firmware (pipeline on oracle perception, mission, supervisor, recorder) runs
against ``sim_hal``'s :class:`~sim_hal.rig.SimRig` on the bundled warehouse map, as
``rover-fw sim`` does, with what a fault needs on the test's side:

- the ESC driver's bus goes through a :class:`~sim_hal.esc.faults.FaultPlan` (bus-off);
- :class:`FaultyPerception` makes a pipeline stage raise, hang or take longer;
- the recorder's folder can be a small tmpfs (:class:`SmallDisk`) that a fault fills;
- :class:`BusWatch` keeps every command frame that reaches the simulated ESC node,
  :class:`TruthScans` what truly lies around the robot, and :class:`RecordTap` every
  item handed to the recorder, so a judge can compare the three afterwards.

:func:`run_mission` runs one mission with one :class:`Fault` (docs/reliability.md,
"Fault matrix"); ``tests/support/fault_matrix.py`` holds the faults and the judge.
"""

from __future__ import annotations

import bisect
import contextlib
import errno
import math
import shutil
import subprocess
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from drivers.esc.can_link import CanLink, bus_opener
from drivers.esc.dronecan_bus import DroneCanEscBus
from hal.interfaces import Clock, DeviceHealth
from hal.kinematics import Drive
from hal.perception import Perception
from hal.types import Frame, LaserScan, MotionCommand, Pose, WheelCommand
from rover_fw.cli.bench_table import BUNDLED_MAP
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.channels import LogEntry, StateTransition
from rover_fw.runtime.devices import DeviceSet
from rover_fw.runtime.firmware import Firmware
from rover_fw.runtime.oracle_source import OraclePerception
from rover_fw.runtime.recorder import Recorder, mission_recorder
from rover_fw.runtime.trips import EventKind, SupervisorEvent
from sim_hal.camera import SimCamera
from sim_hal.esc.faults import FaultPlan, faulty_opener
from sim_hal.oracle import Oracle
from sim_hal.rig import SimRig
from statemachine.machine import TransitionRecord

from .polling import wait_until

TARGET = "a brown teddy bear"
#: the kinds the recording reader gives back, compared item by item with what was handed over
READ_BACK = (Frame, MotionCommand, WheelCommand, Pose, LaserScan, Perception, StateTransition)
READ_BACK += (SupervisorEvent, LogEntry)
TRUTH_RAYS = 180  # 2 deg apart: 1.4 cm at 0.4 m
TRUTH_EVERY_STEPS = 5  # one truth scan per 5 world steps (50 ms of sim time)
MOVING_MPS = 0.02  # a frame translating slower than this drives toward nothing


def mission_config(rtf: float = 1.0, seed: int = 0) -> RoverConfig:
    """The fault runs' rover: oracle perception, a small camera, no ground station or live
    view, simulated time at ``rtf`` x real time. TinyRenderer: at 160 x 120 it renders in
    16 ms against EGL's 44 here, and it leaves no EGL context behind (the first triton
    import after an EGL render crashes the process, see ``try_clip``)."""
    return RoverConfig.model_validate(
        {
            "pipeline": {"perception": "oracle"},
            "camera": {"width": 160, "height": 120},
            "gcs": {"endpoint": None},
            "live_view": {"enabled": False},
            "sim": {"real_time_factor": rtf, "seed": seed, "render_backend": "tiny"},
        }
    )


class FaultyPerception:
    """The oracle's three stages, each able to fail on demand the way a real one would.

    ``infer_s`` is the simulated cost of one inference (the renderer already did the
    oracle's, so without it inference is free); ``slowdown`` multiplies it; ``raising``
    makes correlation raise; ``hang`` blocks inference until released.
    """

    def __init__(self, inner: OraclePerception, clock: Clock, infer_s: float = 0.1) -> None:
        self.inner = inner
        self.clock = clock
        self.infer_s = infer_s
        self.slowdown = 1.0
        self.raising = False
        self._running = threading.Event()
        self._running.set()

    def hang(self, hung: bool = True) -> None:
        """Block every inference from now on (or release the blocked one)."""
        if hung:
            self._running.clear()
        else:
            self._running.set()

    def preprocess(self, frame: Frame) -> Any:
        return self.inner.preprocess(frame)

    def infer(self, view: Any) -> Any:
        self._running.wait(120.0)  # bounded: a forgotten release must not hang the suite
        if self.infer_s > 0:
            self.clock.sleep(self.infer_s * self.slowdown)
        return self.inner.infer(view)

    def correlate(self, view: Any) -> Perception:
        if self.raising:
            raise RuntimeError("injected fault: the correlation stage raised")
        return self.inner.correlate(view)

    def reset_mission(self) -> None:
        self.inner.reset_mission()


class FaultUnavailableError(RuntimeError):
    """This machine cannot stage the fault (e.g. no permission to mount a tmpfs)."""


class SmallDisk:
    """A tmpfs of ``size_mb`` at ``path`` (needs root) that :meth:`fill` fills to the last byte."""

    def __init__(self, path: Path, size_mb: int = 32) -> None:
        self.path = path
        path.mkdir(parents=True, exist_ok=True)
        done = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={size_mb}m", "rover-fault-disk", str(path)],
            capture_output=True,
            text=True,
            check=False,
        )
        if done.returncode != 0:
            raise FaultUnavailableError(f"cannot mount a tmpfs at {path}: {done.stderr.strip()}")
        self._filler = path / "filler.bin"

    def fill(self) -> int:
        """Write zeros until the disk is full (ENOSPC); the bytes written."""
        block = bytes(1 << 20)
        written = 0
        with open(self._filler, "ab", buffering=0) as f:
            for size in (len(block), 4096, 1):
                try:
                    while True:
                        written += f.write(block[:size])
                except OSError as exc:
                    if exc.errno != errno.ENOSPC:
                        raise
        return written

    def free(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            self._filler.unlink()

    def close(self, keep: Path | None = None) -> Path | None:
        """Unmount; ``keep`` (a file on the disk) is copied out first, its new path returned."""
        kept = None
        if keep is not None and keep.exists():
            kept = self.path.parent / f"{self.path.name}-{keep.name}"
            shutil.copyfile(keep, kept)
        subprocess.run(["umount", "-l", str(self.path)], capture_output=True, check=False)
        return kept


@dataclass(frozen=True)
class BusFrame:
    """One command for all four wheels as the ESC node received it (sim clock)."""

    t: float
    rpm: tuple[float, ...]  # rover-forward motor rpm per wheel, WHEEL_NAMES order

    @property
    def moving(self) -> bool:
        return any(r != 0.0 for r in self.rpm)


class BusWatch:
    """Every command frame that reaches the simulated ESCs (``SimEscNode.on_command``)."""

    def __init__(self, rig: SimRig, config: RoverConfig) -> None:
        self._clock = rig.clock
        esc = config.esc
        self._sign = dict(zip(esc.wheel_ids, esc.wheel_direction, strict=True))
        self._order = list(esc.wheel_ids)
        self._last = rig.esc.params.esc_ids[-1]  # the node hands over a frame's ids in order
        self._pending: dict[int, float] = {}
        self.frames: list[BusFrame] = []
        rig.esc.on_command = self._on_command

    def _on_command(self, esc_id: int, rpm: float, _wall: float) -> None:
        self._pending[esc_id] = rpm * self._sign.get(esc_id, 1)
        if esc_id == self._last:
            rpms = tuple(self._pending.get(i, 0.0) for i in self._order)
            self.frames.append(BusFrame(self._clock.now(), rpms))
            self._pending.clear()


class TruthScans:
    """What truly lies around the robot: a dense noiseless ray fan every few world steps."""

    def __init__(self, rig: SimRig, config: RoverConfig) -> None:
        self._world = rig.world
        mount = math.radians(config.lidar.mount_yaw_deg)
        self._lidar_angles = np.linspace(-math.pi, math.pi, TRUTH_RAYS, endpoint=False)
        self.angles = self._lidar_angles + mount  # body frame
        self.times: list[float] = []
        self.ranges: list[np.ndarray] = []
        self._steps = 0
        rig.loop.add_hook(self._sample)

    def _sample(self, t: float) -> None:
        self._steps += 1
        if self._steps % TRUTH_EVERY_STEPS == 0:
            self.ranges.append(self._world.raycast(self._lidar_angles, max_range=3.0))
            self.times.append(t)

    def at(self, t: float) -> np.ndarray | None:
        """The newest truth scan at or before ``t``."""
        i = bisect.bisect_right(self.times, t) - 1
        return self.ranges[i] if i >= 0 else None


def zone_intrusion(
    ranges: np.ndarray, angles: np.ndarray, motion: tuple[float, float], radius: float, reach: float
) -> float | None:
    """Distance along ``motion`` (body vx, vy) of the nearest return inside the band of
    half-width ``radius`` reaching ``radius + reach`` ahead; None when clear or not moving."""
    vx, vy = motion
    speed = math.hypot(vx, vy)
    if speed < MOVING_MPS:
        return None
    ux, uy = vx / speed, vy / speed
    ok = np.isfinite(ranges)
    px, py = ranges[ok] * np.cos(angles[ok]), ranges[ok] * np.sin(angles[ok])
    along = px * ux + py * uy
    across = np.abs(px * uy - py * ux)
    inside = (along >= 0) & (along <= radius + reach) & (across <= radius)
    return float(along[inside].min()) if inside.any() else None


@dataclass(frozen=True)
class Handed:
    """One item handed to the recorder (kept small: no images held for the whole run)."""

    at: float  # sim clock when it was handed over
    kind: str  # its type's name
    stamp: float | None  # its own time, for the kinds the reader gives back
    queued: bool  # False: dropped (and counted) by the recorder


class RecordTap:
    """Every item handed to the recorder, as a :class:`Handed`."""

    def __init__(self, recorder: Recorder, clock: Clock) -> None:
        self.items: list[Handed] = []
        inner = recorder.record

        def record(item: object) -> bool:
            queued = inner(item)
            stamp = stamp_of(item) if isinstance(item, READ_BACK) else None
            self.items.append(Handed(clock.now(), type(item).__name__, stamp, queued))
            return queued

        recorder.record = record  # type: ignore[method-assign]


def stamp_of(item: object) -> float:
    """The item's own time: ``stamp`` or (supervisor events) ``time``."""
    value = getattr(item, "stamp", None)
    return float(value if value is not None else item.time)


class Fault(Protocol):
    """One row of the matrix: how to cause a fault and end it (tests/support/fault_matrix.py)."""

    name: str
    duration_s: float  # sim seconds between inject and clear
    needs_disk: bool

    def prepare(self, rig: SimRig) -> None: ...  # before the devices run (e.g. old errors)
    def inject(self, mission: MissionUnderFault) -> None: ...
    def clear(self, mission: MissionUnderFault) -> None: ...


@dataclass
class MissionUnderFault:
    """Everything a fault can reach, and the watchers around the firmware."""

    config: RoverConfig
    rig: SimRig
    devices: DeviceSet
    fw: Firmware
    recorder: Recorder
    plan: FaultPlan
    perception: FaultyPerception
    watch: BusWatch
    truth: TruthScans
    tap: RecordTap
    disk: SmallDisk | None
    started: float

    def now(self) -> float:
        """Mission time: sim seconds since the firmware started."""
        return self.rig.clock.now() - self.started

    def camera(self) -> SimCamera:
        camera = self.devices.camera
        assert isinstance(camera, SimCamera), camera
        return camera


@dataclass
class MissionRun:
    """What one mission under one fault left behind, for the judge."""

    config: RoverConfig
    started: float  # sim clock at the firmware's start; every time below is on that clock
    inject_at: float | None  # None: the mission ended before the fault was due
    clear_at: float | None
    ended_at: float
    events: list[SupervisorEvent]
    frames: list[BusFrame]
    truth: TruthScans
    transitions: list[TransitionRecord]
    state: str
    reason: str
    contacts: int
    handed: list[Handed]
    recording: Path | None
    recorder_failed: str | None
    notes: list[str] = field(default_factory=list)


def _esc_with_fault_plan(config: RoverConfig, rig: SimRig, plan: FaultPlan) -> DroneCanEscBus:
    """The firmware's DroneCAN driver on the rig's bus, its controller able to fail (bus-off)."""
    link = CanLink(
        faulty_opener(bus_opener("virtual", rig.can_channel), plan),
        DeviceHealth(),
        name="dronecan-esc",
        retry_min_s=config.esc.bus_retry_min_s,
        retry_max_s=config.esc.bus_retry_max_s,
    )
    return DroneCanEscBus(link, config.esc, config.geometry, rig.clock)


@contextlib.contextmanager
def mission_under_fault(
    config: RoverConfig, folder: Path, fault: Fault
) -> Iterator[MissionUnderFault]:
    """Build the rig (prepared for ``fault``) and the firmware, start them, yield;
    everything is closed after."""
    folder.mkdir(parents=True, exist_ok=True)
    disk = SmallDisk(folder / "disk") if fault.needs_disk else None
    rig: SimRig | None = None
    devices: DeviceSet | None = None
    recorder: Recorder | None = None
    fw: Firmware | None = None
    try:
        rig = SimRig(config, BUNDLED_MAP, start="start", target_at="target")
        fw_config = config.with_devices(rig.device_strings())
        watch, truth = BusWatch(rig, config), TruthScans(rig, config)
        fault.prepare(rig)
        rig.start()
        devices = DeviceSet.from_config(fw_config, **rig.device_context())
        plan = FaultPlan()
        devices.esc.close()
        devices.esc = _esc_with_fault_plan(fw_config, rig, plan)
        perception = FaultyPerception(
            OraclePerception(
                Oracle(devices.camera, fw_config),
                fw_config.sim.oracle.descriptor_dim,
                fw_config.familiarity,
            ),
            rig.clock,
        )
        recorder = mission_recorder(
            fw_config,
            rig.clock,
            target=TARGET,
            folder=disk.path if disk is not None else folder,
            metadata={"perception": "oracle", "target": TARGET},
        )
        assert recorder is not None, "the fault runs record"
        tap = RecordTap(recorder, rig.clock)
        fw = Firmware(
            fw_config,
            devices,
            perception,
            target=TARGET,
            perception_label="oracle",
            recorder=recorder,
            gcs=False,
            truth=rig.truth,
        )
        fw.start()
        yield MissionUnderFault(
            fw_config, rig, devices, fw, recorder, plan, perception, watch, truth, tap, disk,
            started=rig.clock.now(),
        )  # fmt: skip
    finally:
        if fw is not None:
            fw.stop()
        if recorder is not None:
            recorder.close()
        if devices is not None:
            devices.close()
        if rig is not None:
            rig.close()


def _wait_sim(
    mission: MissionUnderFault, until: Callable[[], bool], sim_s: float, what: str
) -> bool:
    """Wait until ``until()`` holds or ``sim_s`` more sim seconds pass; True if it held."""
    deadline = mission.rig.clock.now() + sim_s
    rtf = max(mission.config.sim.real_time_factor, 0.05)
    wait_until(
        lambda: until() or mission.rig.clock.now() >= deadline,
        what=what,
        timeout=30.0 + 4.0 * sim_s / rtf,  # wall bound: a stalled sim fails, never hangs
        interval=0.02,
    )
    return until()


def run_mission(
    fault: Fault,
    folder: Path,
    config: RoverConfig,
    *,
    inject_at: float = 6.0,
    resume_within_s: float = 15.0,
    settle_s: float = 2.0,
    to_the_end_s: float | None = None,
    on_start: Callable[[MissionUnderFault], None] | None = None,
) -> MissionRun:
    """One mission with ``fault`` injected ``inject_at`` sim seconds in and cleared
    ``fault.duration_s`` later.

    Afterwards it runs until the supervisor released the wheels and ``settle_s`` more (at
    most ``resume_within_s``), or, with ``to_the_end_s``, until the mission ends (at most
    that long in all). The recording is closed before it is returned. ``on_start`` sees
    the running mission first (the soak samples its recorder).
    """
    notes: list[str] = []
    inject_t = clear_t = None
    with mission_under_fault(config, folder, fault) as m:
        if on_start is not None:
            on_start(m)
        ended = m.fw.finished.is_set
        if not _wait_sim(m, ended, inject_at, "the mission to reach the fault"):
            fault.inject(m)
            inject_t = m.rig.clock.now()  # after: a clock jump or a filled disk takes effect
            _wait_sim(m, lambda: False, fault.duration_s, f"{fault.name} to last")
            clear_t = m.rig.clock.now()
            fault.clear(m)
        if to_the_end_s is not None:
            _wait_sim(m, ended, max(0.0, to_the_end_s - m.now()), "the mission to end")
        elif clear_t is not None:
            released = _wait_sim(
                m, lambda: not m.fw.supervisor.halted, resume_within_s, "the wheels released"
            )
            if released:
                _wait_sim(m, ended, settle_s, "the mission to go on")
            else:
                notes.append(f"still held after {resume_within_s:g} s: {m.fw.supervisor.reasons}")
        state, reason = m.fw.mission.state, m.fw.mission.outcome or ""
        ended_at = m.rig.clock.now()
    kept = m.recorder.path
    if m.disk is not None:
        kept = m.disk.close(keep=kept)
    stats = m.recorder.stats()
    return MissionRun(
        config=m.config,
        started=m.started,
        inject_at=inject_t,
        clear_at=clear_t,
        ended_at=ended_at,
        events=m.fw.supervisor.events(),
        frames=list(m.watch.frames),
        truth=m.truth,
        transitions=list(m.fw.log.transitions),
        state=state,
        reason=reason,
        contacts=m.rig.world.contact_count,
        handed=list(m.tap.items),
        recording=kept,
        recorder_failed=stats.failed,
        notes=notes,
    )


def hold_windows(events: list[SupervisorEvent], end: float) -> list[tuple[float, float, str]]:
    """(start, end, checks) of each stretch with at least one trip active; open ones end at
    ``end``."""
    active: dict[str, float] = {}
    windows: list[tuple[float, float, str]] = []
    start: float | None = None
    names: set[str] = set()
    for e in events:
        if e.kind is EventKind.TRIP:
            if not active:
                start, names = e.time, set()
            active[e.check] = e.time
            names.add(e.check)
        elif e.kind in (EventKind.RESUME, EventKind.RESET) and e.check in active:
            del active[e.check]
            if not active and start is not None:
                windows.append((start, e.time, ",".join(sorted(names))))
                start = None
    if active and start is not None:
        windows.append((start, end, ",".join(sorted(names))))
    return windows


def wheels_to_body(config: RoverConfig) -> Callable[[tuple[float, ...]], tuple[float, float]]:
    """Bus rpm (rover-forward, per wheel) -> the body translation they drive (vx, vy)."""
    drive = Drive(config.geometry)

    def body(rpm: tuple[float, ...]) -> tuple[float, float]:
        vx, vy, _ = drive.body_from_motor_rpm(np.asarray(rpm, dtype=float))
        return vx, vy

    return body
