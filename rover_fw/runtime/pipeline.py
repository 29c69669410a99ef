"""The four-stage perception/decision pipeline, concurrent or sequential.

Stages (preprocess, inference, correlation, decision) are plain callables. In
concurrent mode each runs on its own thread and takes only the newest output of
the stage before it (:class:`LatestSlot`), so a slow stage drops stale frames
instead of queueing them; in sequential mode one thread runs them back to back,
for comparison. Every frame carries its capture stamp through the stages, and
the per-stage times, drops, throughput and decision delay are measured.

A concurrent stage starts its next item just in time for the stage after it
(:meth:`Pipeline._wait_for_turn`): when that stage is expected to be free, less this
stage's own time. Without it the slicer cut every camera frame (30 a second, 5 ms
each) while the encoder took one in ten, and those cycles came off the encoder's
cores; with it each frame that is sliced is also encoded, and it is the newest one.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from hal.interfaces import Clock
from hal.types import Frame
from rover_fw.runtime.mailbox import Closed, LatestSlot

log = logging.getLogger(__name__)

STAGE_NAMES = ("preprocess", "inference", "correlation", "decision")


@dataclass
class Packet:
    """One frame's way through the stages."""

    seq: int
    stamp: float  # capture time of the frame
    value: Any
    stage_seconds: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Stage:
    name: str
    fn: Callable[[Any], Any]


class StageStats:
    """Run times of one stage (wall seconds; the work itself, not the waiting)."""

    def __init__(self, window: int = 2000) -> None:
        self.processed = 0
        self.failed = 0
        self.seconds: deque[float] = deque(maxlen=window)
        self.last_error: str | None = None

    def median(self) -> float:
        return float(np.median(self.seconds)) if self.seconds else float("nan")


class DelayMeter:
    """Decision delay (capture stamp -> first wheel command that used it) and throughput."""

    def __init__(self, window: int = 5000) -> None:
        self._lock = threading.Lock()
        self._delays: deque[float] = deque(maxlen=window)
        self._sent_at: deque[float] = deque(maxlen=window)
        self._last_source: float | None = None

    def on_command_sent(self, source_stamp: float | None, now: float) -> None:
        """Call for every wheel command sent; counts each source frame once."""
        if source_stamp is None:
            return
        with self._lock:
            if source_stamp == self._last_source:
                return
            self._last_source = source_stamp
            self._delays.append(now - source_stamp)
            self._sent_at.append(now)

    def delays(self) -> np.ndarray:
        with self._lock:
            return np.array(self._delays, dtype=float)

    def percentile(self, q: float) -> float:
        d = self.delays()
        return float(np.percentile(d, q)) if d.size else float("nan")

    def throughput(self) -> float:
        """Decisions per second over the recorded window."""
        with self._lock:
            if len(self._sent_at) < 2:
                return float("nan")
            span = self._sent_at[-1] - self._sent_at[0]
            return (len(self._sent_at) - 1) / span if span > 0 else float("nan")


class Pipeline:
    """Runs ``stages`` on frames from ``source`` and hands each result to ``sink``."""

    def __init__(
        self,
        source: Callable[[float], Frame | None],
        stages: Sequence[Stage],
        sink: Callable[[Any, Packet], None],
        clock: Clock,
        mode: Literal["concurrent", "sequential"] = "concurrent",
    ) -> None:
        if not stages:
            raise ValueError("a pipeline needs at least one stage")
        self._source = source
        self._stages = list(stages)
        self._sink = sink
        self._clock = clock
        self.mode = mode
        self.stats = {s.name: StageStats() for s in self._stages}
        self.frames_in = 0
        self._slots: list[LatestSlot[Packet]] = [LatestSlot() for _ in self._stages]
        self._busy_since: list[float | None] = [None] * len(self._stages)
        self._turns = threading.Condition()  # notified when a stage takes or finishes an item
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    # -- running -----------------------------------------------------------------
    def start(self) -> None:
        if self._threads:
            raise RuntimeError("pipeline already started")
        if self.mode == "sequential":
            self._threads = [threading.Thread(target=self._run_sequential, name="pipeline")]
        else:
            self._threads = [threading.Thread(target=self._run_source, name="pipe-source")]
            self._threads += [
                threading.Thread(target=self._run_stage, args=(i,), name=f"pipe-{s.name}")
                for i, s in enumerate(self._stages)
            ]
        for t in self._threads:
            t.daemon = True
            t.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        for slot in self._slots:
            slot.close()
        with self._turns:
            self._turns.notify_all()
        deadline = time.monotonic() + timeout
        for t in self._threads:
            t.join(max(0.0, deadline - time.monotonic()))
        alive = [t.name for t in self._threads if t.is_alive()]
        if alive:
            log.warning("pipeline threads still running after stop: %s", alive)

    def __enter__(self) -> Pipeline:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- one frame ---------------------------------------------------------------
    def _read(self) -> Packet | None:
        frame = self._source(0.2)
        if frame is None:
            return None
        self.frames_in += 1
        return Packet(seq=frame.seq, stamp=frame.stamp, value=frame)

    def _apply(self, index: int, packet: Packet) -> Packet | None:
        """Run stage ``index`` on ``packet``; a failing stage drops the frame, counted."""
        stage = self._stages[index]
        stats = self.stats[stage.name]
        t0 = time.perf_counter()
        try:
            value = stage.fn(packet.value)
        except Exception as exc:  # a stage error must never stop the rover's pipeline
            stats.failed += 1
            stats.last_error = f"{type(exc).__name__}: {exc}"
            log.exception("stage %s failed on frame %d", stage.name, packet.seq)
            return None
        dt = time.perf_counter() - t0
        stats.processed += 1
        stats.seconds.append(dt)
        packet.stage_seconds[stage.name] = dt
        packet.value = value
        return packet

    def _deliver(self, packet: Packet) -> None:
        try:
            self._sink(packet.value, packet)
        except Exception:
            log.exception("pipeline sink failed on frame %d", packet.seq)

    def _run_sequential(self) -> None:
        while not self._stop.is_set():
            packet = self._read()
            for i in range(len(self._stages)):
                if packet is None:
                    break
                packet = self._apply(i, packet)
            if packet is not None:
                self._deliver(packet)

    def _run_source(self) -> None:
        while not self._stop.is_set():
            packet = self._read()
            if packet is not None:
                self._slots[0].put(packet)

    def _run_stage(self, index: int) -> None:
        inbox = self._slots[index]
        last = index == len(self._stages) - 1
        while not self._stop.is_set():
            if not last and not self._wait_for_turn(index):
                return
            try:
                packet = inbox.get(timeout=0.2)
            except Closed:
                return
            if packet is None:
                continue
            self._set_busy(index, time.perf_counter())
            try:
                out = self._apply(index, packet)
            finally:
                self._set_busy(index, None)
            if out is None:
                continue
            if last:
                self._deliver(out)
            else:
                self._slots[index + 1].put(out)

    def _set_busy(self, index: int, since: float | None) -> None:
        with self._turns:
            self._busy_since[index] = since
            self._turns.notify_all()

    def _wait_for_turn(self, index: int) -> bool:
        """Wait until stage ``index``'s next result would be taken as soon as it is ready.

        That is: the next stage has taken the previous result, and is expected to finish
        its item (its median time after it started) within this stage's median time (half
        again as margin). Until both stages have times, there is no waiting. False when
        the pipeline stops meanwhile.
        """
        nxt, own = index + 1, self.stats[self._stages[index].name]
        ahead = self.stats[self._stages[nxt].name]
        with self._turns:
            while not self._stop.is_set():
                if self._slots[nxt].peek() is not None:  # its input still waits to be taken
                    self._turns.wait(0.2)
                    continue
                since = self._busy_since[nxt]
                if since is None or not (own.seconds and ahead.seconds):
                    return True
                wait = since + ahead.median() - 1.5 * own.median() - time.perf_counter()
                if wait <= 0:
                    return True
                self._turns.wait(wait)
        return False

    # -- read-outs ---------------------------------------------------------------
    def dropped(self) -> dict[str, int]:
        """Frames dropped in front of each stage because a newer one arrived first."""
        return {s.name: self._slots[i].dropped for i, s in enumerate(self._stages)}

    def summary(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "frames_in": self.frames_in,
            "stages": {
                name: {
                    "processed": st.processed,
                    "failed": st.failed,
                    "median_s": st.median(),
                    "dropped_before": self.dropped()[name],
                }
                for name, st in self.stats.items()
            },
        }
