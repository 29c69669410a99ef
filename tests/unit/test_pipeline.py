"""The 4-stage pipeline: newest result wins, stages overlap, failures are contained."""

from __future__ import annotations

import itertools
import threading
import time

import numpy as np
import pytest
from support import wait_until

from drivers.clock import SystemClock
from hal.types import Frame
from rover_fw.runtime.mailbox import Closed, LatestSlot
from rover_fw.runtime.pipeline import DelayMeter, Packet, Pipeline, Stage


class FrameSource:
    """A camera stand-in producing a new frame every ``period`` seconds (bounded count)."""

    def __init__(self, period: float = 0.002, limit: int = 400) -> None:
        self.period = period
        self.counter = itertools.count()
        self.limit = limit
        self.image = np.zeros((8, 8, 3), np.uint8)

    def __call__(self, timeout: float) -> Frame | None:
        seq = next(self.counter)
        if seq >= self.limit:
            time.sleep(min(timeout, 0.01))
            return None
        time.sleep(self.period)
        return Frame(self.image, stamp=time.monotonic(), seq=seq)


class Tracker:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.active = 0
        self.max_active = 0

    def stage(self, name: str, seconds: float):
        def fn(value):
            with self.lock:
                self.active += 1
                self.max_active = max(self.max_active, self.active)
            time.sleep(seconds)
            with self.lock:
                self.active -= 1
            return (*value, name) if isinstance(value, tuple) else (value.seq, name)

        return Stage(name, fn)


def _stages(tracker: Tracker, slow: float = 0.01) -> list[Stage]:
    return [
        tracker.stage("preprocess", 0.002),
        tracker.stage("inference", slow),
        tracker.stage("correlation", 0.002),
        tracker.stage("decision", 0.002),
    ]


def test_latest_slot_keeps_only_the_newest_and_counts_drops() -> None:
    slot: LatestSlot[int] = LatestSlot()
    for i in range(5):
        slot.put(i)
    assert slot.get(0.0) == 4
    assert slot.dropped == 4
    assert slot.get(0.0) is None
    slot.close()
    with pytest.raises(Closed):
        slot.get(0.1)


def test_concurrent_mode_drops_stale_frames_and_delivers_in_order() -> None:
    tracker = Tracker()
    delivered: list[Packet] = []
    pipe = Pipeline(
        FrameSource(),
        _stages(tracker, slow=0.02),
        lambda v, p: delivered.append(p),
        SystemClock(),
        "concurrent",
    )
    with pipe:
        wait_until(lambda: len(delivered) >= 20, timeout=10.0, what="20 packets delivered")
    seqs = [p.seq for p in delivered]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    assert pipe.dropped()["preprocess"] > 0  # stale camera frames were skipped ...
    # ... before the slicer, not after it: each frame sliced is also encoded (the slicer
    # waits for its turn), so no stage burns the slow stage's cores on dropped frames
    assert pipe.stats["preprocess"].processed <= pipe.stats["inference"].processed + 2
    assert pipe.dropped()["inference"] == 0
    assert pipe.frames_in > len(delivered)
    assert tracker.max_active >= 2  # stages ran at the same time
    assert set(delivered[0].stage_seconds) == {"preprocess", "inference", "correlation", "decision"}
    assert delivered[-1].value[-4:] == ("preprocess", "inference", "correlation", "decision")


def test_sequential_mode_runs_one_stage_at_a_time() -> None:
    tracker = Tracker()
    delivered: list[Packet] = []
    pipe = Pipeline(
        FrameSource(),
        _stages(tracker),
        lambda v, p: delivered.append(p),
        SystemClock(),
        "sequential",
    )
    with pipe:
        wait_until(lambda: len(delivered) >= 10, timeout=10.0, what="10 packets delivered")
    assert tracker.max_active == 1
    assert sum(pipe.dropped().values()) == 0
    seqs = [p.seq for p in delivered]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))


@pytest.mark.parametrize("mode", ["concurrent", "sequential"])
def test_a_failing_stage_drops_that_frame_and_the_pipeline_goes_on(mode: str) -> None:
    def flaky(value):
        if value.seq % 3 == 0:
            raise ValueError("bad tile")
        return value

    delivered: list[Packet] = []
    pipe = Pipeline(
        FrameSource(),
        [Stage("preprocess", flaky), Stage("decision", lambda v: v)],
        lambda v, p: delivered.append(p),
        SystemClock(),
        mode,  # type: ignore[arg-type]
    )
    with pipe:
        wait_until(
            lambda: len(delivered) >= 10 and pipe.stats["preprocess"].failed >= 3,
            timeout=10.0,
            what="10 packets delivered past 3 failed preprocess calls",
        )
    assert all(p.seq % 3 for p in delivered)
    assert "bad tile" in (pipe.stats["preprocess"].last_error or "")


def test_stop_ends_every_thread() -> None:
    pipe = Pipeline(FrameSource(), _stages(Tracker()), lambda v, p: None, SystemClock())
    pipe.start()
    time.sleep(0.05)
    pipe.stop()
    assert not any(t.is_alive() for t in pipe._threads)


def test_delay_meter_counts_each_source_frame_once() -> None:
    meter = DelayMeter()
    for i in range(10):
        for k in range(3):  # the supervisor re-sends the same decision every tick
            meter.on_command_sent(source_stamp=float(i), now=i + 0.1 + 0.01 * k)
    meter.on_command_sent(None, 99.0)
    assert meter.delays() == pytest.approx([0.1] * 10)
    assert meter.percentile(50) == pytest.approx(0.1)
    assert meter.throughput() == pytest.approx(1.0)
