"""Mission recorder: one MCAP file per mission that survives a crash and never stalls the rover.

Callers on any thread (camera, pipeline stages, supervisor, state machine, logging)
hand objects to :meth:`Recorder.record` (or the typed shortcuts); that only stamps
the log time and puts them on a bounded queue, so it never blocks: when the queue is
full, or too many camera frames are waiting, the item is dropped and counted. One
writer thread encodes each object once, in the configured profile (docs/recording.md),
into the messages of every channel it feeds, and hands them to the sinks: the MCAP
file and, when enabled, the live view (:mod:`rover_fw.runtime.live_view`).

Chunks are small and closed at least every ``recorder.flush_interval_s`` (then
flushed, and fsynced when configured), so a killed process loses only the last
interval; the file then has no footer, which
:func:`rover_fw.runtime.recording_reader.read_recording` reads in stream mode.
Log times are wall clock (:class:`~rover_fw.runtime.channels.TimeBase`); the run
metadata holds the time base, the profile, the version and the config.
Objects handed over must not be mutated afterwards (they are encoded later).
"""

from __future__ import annotations

import json
import logging
import os
import queue
import re
import threading
import time
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from hal.interfaces import Clock, DeviceHealth
from hal.perception import Perception
from hal.types import Frame, LaserScan, MotionCommand, Pose, WheelCommand
from rover_fw import __version__
from rover_fw.config.schema import Recorder as RecorderSettings
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.channels import (
    RECORDABLE,
    RECORDER_METADATA,
    RUN_METADATA,
    ChannelEncoder,
    Encoded,
    GridMap,
    LogEntry,
    MapAlignment,
    Profile,
    StateTransition,
    TimeBase,
    profile,
    topics,
)
from rover_fw.runtime.channels.codec import TOPIC_OF
from rover_fw.runtime.live_view import LiveView, LiveViewError
from rover_fw.runtime.report import MapLayer
from rover_fw.runtime.trips import SupervisorEvent
from statemachine.look_around import LookAroundResult

log = logging.getLogger(__name__)

#: the recorder's file names; a report folder keeps only the newest mission's
RECORDING_NAME = re.compile(r"^\d{8}-\d{6}_[A-Za-z0-9-]+(-\d+)?\.mcap$")
_CLOSE = object()


@dataclass(frozen=True)
class RecorderStats:
    queued: dict[str, int]  # by the channel an object is recorded on (its first channel)
    written: dict[str, int]  # messages, by channel
    dropped: dict[str, int]
    flushed_messages: int  # messages on disk (handed to the OS, fsynced if configured)
    flushes: int
    failed: str | None  # the I/O error that stopped writing the file, if any


_FIRST_CHANNEL: dict[type, str] = {
    Frame: topics.CAMERA,
    Pose: topics.ODOMETRY,
    MapAlignment: topics.TF,
    GridMap: topics.MAP,
    LookAroundResult: topics.SCENE,
}


def _channel_of(item: object) -> str:
    """The channel an object is counted on: the first it feeds."""
    return _FIRST_CHANNEL.get(type(item)) or TOPIC_OF[type(item)]


class McapSink:
    """The MCAP file: header and channels at start, small chunks, stats and footer at close."""

    def __init__(self, path: Path, settings: RecorderSettings, prof: Profile) -> None:
        self.path = path
        self.settings = settings
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] = open(path, "xb")  # noqa: SIM115 - closed by finish()
        try:
            # data CRCs: the reader's DataEnd check then names damage that MCAP readers
            # would otherwise skip without a word (a damaged record opcode)
            self._writer = Writer(
                self._file,
                chunk_size=settings.chunk_size_bytes,
                compression=CompressionType.ZSTD,
                enable_data_crcs=True,
            )
            self._writer.start(profile=prof.mcap_profile, library=f"rover-fw/{__version__}")
            self._channels: dict[str, int] = {}
            for t in prof.topics.values():
                schema_id = self._writer.register_schema(
                    t.schema_name, prof.schema_encoding, t.schema
                )
                self._channels[t.topic] = self._writer.register_channel(
                    t.topic, prof.message_encoding, schema_id
                )
        except BaseException:
            self._file.close()
            raise

    def metadata(self, name: str, values: Mapping[str, str]) -> None:
        self._writer.add_metadata(name, dict(values))

    def write(self, message: Encoded, log_ns: int) -> None:
        self._writer.add_message(
            self._channels[message.topic],
            log_time=log_ns,
            data=message.data,
            publish_time=message.publish_ns,
            sequence=message.sequence,
        )

    def flush(self) -> None:
        self._writer.flush()
        if self.settings.fsync:
            os.fsync(self._file.fileno())

    def finish(self, stats: Mapping[str, str]) -> None:
        """The last chunk, then the stats, the summary and the footer."""
        try:
            self._writer.flush()
            self._writer.add_metadata(RECORDER_METADATA, dict(stats))
            self._writer.finish()
            self._file.flush()
            if self.settings.fsync:
                os.fsync(self._file.fileno())
        finally:
            self._file.close()

    def abandon(self) -> None:
        self._file.close()


class Recorder:
    """Writes ``path`` (and the live view); thread-safe and non-blocking for callers.

    ``path`` None records to the live view only. Use :meth:`for_mission` for a new file.
    """

    def __init__(
        self,
        path: str | Path | None,
        settings: RecorderSettings,
        clock: Clock,
        *,
        config: RoverConfig | None = None,
        metadata: Mapping[str, str] | None = None,
        live: LiveView | None = None,
    ) -> None:
        self.path = None if path is None else Path(path)
        self.settings = settings
        self.live = live
        self._clock = clock
        config = config or RoverConfig()
        meta = {str(k): str(v) for k, v in (metadata or {}).items()}
        self.timebase = TimeBase(clock.now(), time.time_ns())
        self.profile = profile(settings.profile, config)
        self._encoder = ChannelEncoder(
            self.profile, config, self.timebase, target_label=meta.get("target", "")
        )
        self.health = DeviceHealth()
        self._lock = threading.Lock()
        self._queued: Counter[str] = Counter()
        self._written: Counter[str] = Counter()
        self._dropped: Counter[str] = Counter()
        self._pending_frames = 0
        self._flushed = 0
        self._flushes = 0
        self._failed: str | None = None
        self._closed = False
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=settings.queue_size)
        self._file = None if self.path is None else McapSink(self.path, settings, self.profile)
        if self._file is not None:
            self._file.metadata(RUN_METADATA, self._run_metadata(config, meta))
            self._flush()
        if live is not None:
            live.advertise(self.profile)
        self._thread = threading.Thread(target=self._run, name="recorder", daemon=True)
        self._thread.start()

    def _run_metadata(self, config: RoverConfig, extra: Mapping[str, str]) -> dict[str, str]:
        return {
            "version": __version__,
            "profile": self.profile.name,
            "started_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            "started_clock_s": repr(self.timebase.clock_origin_s),
            "started_wall_ns": str(self.timebase.wall_origin_ns),
            "config": json.dumps(config.model_dump(mode="json")),
            **extra,
        }

    @classmethod
    def for_mission(
        cls,
        config: RoverConfig,
        clock: Clock,
        *,
        name: str = "mission",
        folder: str | Path | None = None,
        metadata: Mapping[str, str] | None = None,
        live: LiveView | None = None,
    ) -> Recorder:
        """A new file ``FOLDER/YYYYmmdd-HHMMSS_NAME.mcap`` (never overwrites one)."""
        base = Path(folder if folder is not None else config.recorder.folder).expanduser()
        slug = re.sub(r"[^A-Za-z0-9]+", "-", name).strip("-")[:40] or "mission"
        stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
        for n in range(1000):
            suffix = "" if n == 0 else f"-{n}"
            path = base / f"{stamp}_{slug}{suffix}.mcap"
            if not path.exists():
                try:
                    return cls(
                        path, config.recorder, clock, config=config, metadata=metadata, live=live
                    )
                except FileExistsError:
                    continue
        raise FileExistsError(f"no free recording name for {base / stamp}_{slug}")

    # -- callers' side: never blocks ---------------------------------------------
    def record(self, item: object) -> bool:
        """Queue any recorded type; ``False`` when dropped (counted) or not recordable."""
        if type(item) not in RECORDABLE:
            self.health.error("unknown_type", f"cannot record a {type(item).__name__}")
            return False
        return self._put(_channel_of(item), item)

    def frame(self, frame: Frame) -> bool:
        return self.record(frame)

    def perception(self, result: Perception) -> bool:
        return self.record(result)

    def transition(self, source: str, dest: str, trigger: str = "", reason: str = "") -> bool:
        return self.record(StateTransition(self._clock.now(), source, dest, trigger, reason))

    def motion(self, command: MotionCommand) -> bool:
        return self.record(command)

    def wheel(self, command: WheelCommand) -> bool:
        return self.record(command)

    def pose(self, pose: Pose) -> bool:
        return self.record(pose)

    def scan(self, scan: LaserScan) -> bool:
        return self.record(scan)

    def event(self, event: SupervisorEvent) -> bool:
        return self.record(event)

    def map(self, layer: MapLayer) -> bool:
        """The world's occupancy grid (and the target, where it is known), once per mission."""
        return self.record(GridMap(self._clock.now(), layer))

    def _put(self, channel: str, item: object) -> bool:
        is_frame = channel == topics.CAMERA
        with self._lock:
            if self._closed or (self._failed is not None and self.live is None):
                self._dropped[channel] += 1
                return False
            if is_frame and self._pending_frames >= self.settings.max_pending_frames:
                self._dropped[channel] += 1
                return False
            if is_frame:
                self._pending_frames += 1
            self._queued[channel] += 1
        try:
            self._queue.put_nowait((channel, self.timebase.ns(self._clock.now()), item))
        except queue.Full:
            with self._lock:
                self._dropped[channel] += 1
                self._queued[channel] -= 1
                if is_frame:
                    self._pending_frames -= 1
            return False
        return True

    # -- writer thread -----------------------------------------------------------
    def _run(self) -> None:
        interval = self.settings.flush_interval_s
        last_flush = time.monotonic()
        try:
            while True:
                wait = max(interval - (time.monotonic() - last_flush), 0.0)
                try:
                    item = self._queue.get(timeout=min(wait, 0.1))
                except queue.Empty:
                    item = None
                if item is _CLOSE:
                    break
                if item is not None:
                    self._write(*item)
                if self.live is not None:
                    self.live.tick()
                if time.monotonic() - last_flush >= interval:
                    self._flush()
                    last_flush = time.monotonic()
        finally:
            self._finish()

    def _write(self, channel: str, log_ns: int, item: Any) -> None:
        if channel == topics.CAMERA:
            with self._lock:
                self._pending_frames -= 1
        try:
            messages = self._encoder.encode(item)
        except Exception as exc:  # bad input is counted, never raised into a caller
            self.health.error(f"encode_error:{channel}", f"{channel}: {type(exc).__name__}: {exc}")
            with self._lock:
                self._dropped[channel] += 1
            return
        for message in messages:
            self._to_file(message, log_ns)
            if self.live is not None:
                self.live.write(message, log_ns)
            with self._lock:
                self._written[message.topic] += 1

    def _to_file(self, message: Encoded, log_ns: int) -> None:
        if self._file is None or self._failed is not None:
            return
        try:
            self._file.write(message, log_ns)
        except OSError as exc:
            self._fail(exc)

    def _flush(self) -> None:
        if self._file is None or self._failed is not None:
            return
        try:
            self._file.flush()
        except OSError as exc:
            self._fail(exc)
            return
        with self._lock:
            self._flushed = sum(self._written.values())
            self._flushes += 1

    def _fail(self, exc: OSError) -> None:
        message = f"{self.path}: {type(exc).__name__}: {exc}"
        self.health.error("io_error", message)
        log.error("recorder stopped writing: %s", message)
        with self._lock:
            self._failed = message

    def _finish(self) -> None:
        """Write what is still queued, then the stats and the footer; close the file and view."""
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                break
            if item is not _CLOSE:
                self._write(*item)
        try:
            self._finish_file()
        finally:
            if self.live is not None:
                self.live.close()

    def _finish_file(self) -> None:
        if self._file is None:
            return
        if self._failed is not None:
            self._file.abandon()
            return
        stats = self.stats()
        try:
            self._file.finish(
                {
                    "written": json.dumps(stats.written),
                    "dropped": json.dumps(stats.dropped),
                    "errors": json.dumps(self.health.snapshot()),
                }
            )
        except OSError as exc:
            self._fail(exc)
            return
        with self._lock:
            self._flushed = sum(self._written.values())

    # -- lifetime and read-outs ------------------------------------------------------
    def close(self, timeout: float = 10.0) -> None:
        """Write everything queued, the summary and the footer; idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        try:
            self._queue.put(_CLOSE, timeout=timeout)
        except queue.Full:
            log.error("recorder queue stayed full for %.1f s while closing", timeout)
        self._thread.join(timeout)
        if self._thread.is_alive():
            log.error("recorder writer did not finish within %.1f s: %s", timeout, self.path)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def stats(self) -> RecorderStats:
        with self._lock:
            return RecorderStats(
                queued=dict(self._queued),
                written=dict(self._written),
                dropped=dict(self._dropped),
                flushed_messages=self._flushed,
                flushes=self._flushes,
                failed=self._failed,
            )


class LogForwarder(logging.Handler):
    """Firmware log records onto the ``/log`` channel (never blocks: the recorder drops)."""

    def __init__(self, recorder: Recorder, clock: Clock, level: int | str) -> None:
        super().__init__(level)
        self._recorder = recorder
        self._clock = clock

    def emit(self, record: logging.LogRecord) -> None:
        try:
            message = record.getMessage()
            if record.exc_info:
                message += "\n" + logging.Formatter().formatException(record.exc_info)
            self._recorder.record(
                LogEntry(
                    self._clock.now(),
                    record.levelno,
                    record.name,
                    message,
                    record.pathname,
                    record.lineno or 0,
                )
            )
        except Exception:  # a log call must never fail because of the recording
            self.handleError(record)


def clear_recordings(folder: Path) -> list[Path]:
    """Remove the recordings an earlier mission left in its report folder (one per folder)."""
    old = sorted(p for p in folder.glob("*.mcap") if RECORDING_NAME.match(p.name))
    for path in old:
        path.unlink()
    if old:
        log.warning("report folder %s: replaced the earlier recording %s", folder, old[0].name)
    return old


def mission_recorder(
    config: RoverConfig,
    clock: Clock,
    *,
    target: str,
    folder: Path,
    metadata: Mapping[str, str],
    layer: MapLayer | None = None,
) -> Recorder | None:
    """One mission's recorder, as configured: its file in the report folder (the only one
    there) and the live view; None when both are off. ``layer`` is recorded first."""
    live = None
    if config.live_view.enabled:
        try:
            live = LiveView(config.live_view)
        except LiveViewError as exc:
            log.warning("%s; the mission goes on without it", exc)
    if config.recorder.enabled:
        clear_recordings(folder)
        recorder = Recorder.for_mission(
            config, clock, name=target, folder=folder, metadata=metadata, live=live
        )
    elif live is not None:
        recorder = Recorder(
            None, config.recorder, clock, config=config, metadata=metadata, live=live
        )
    else:
        return None
    if layer is not None:
        recorder.map(layer)
    return recorder
