"""Mission recorder: one MCAP file per mission that survives a crash and never stalls the rover.

Callers on any thread (camera, pipeline stages, supervisor, state machine) hand
objects to :meth:`Recorder.record` (or the typed shortcuts); that only stamps the
log time and puts them on a bounded queue, so it never blocks: when the queue is
full, or too many camera frames are waiting, the item is dropped and counted. One
writer thread encodes (JPEG, JSON) and writes. Chunks are small and closed at least
every ``recorder.flush_interval_s`` (then flushed, and fsynced when configured), so
a killed process loses only the last interval; the file then has no footer, which
:func:`rover_fw.runtime.recording_reader.read_recording` reads in stream mode.

Channels use JSON message encoding with the Foxglove well-known schemas where one
exists (camera: ``foxglove.CompressedImage``, LiDAR: ``foxglove.LaserScan``, odometry:
``foxglove.PoseInFrame`` plus ``foxglove.FrameTransform`` on ``/tf``) and the rover's
own JSON schemas otherwise; the run's config and version are an MCAP metadata record.
Objects handed over must not be mutated afterwards (frames are encoded later).
"""

from __future__ import annotations

import json
import logging
import math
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
from rover_fw.runtime.channels import BY_TYPE, CODECS, EncodeOptions, StateTransition
from rover_fw.runtime.channels.codec import CAMERA, DERIVED, dumps
from rover_fw.runtime.trips import SupervisorEvent

log = logging.getLogger(__name__)

RUN_METADATA = "rover_fw.run"
RECORDER_METADATA = "rover_fw.recorder"
_CLOSE = object()


@dataclass(frozen=True)
class RecorderStats:
    queued: dict[str, int]
    written: dict[str, int]
    dropped: dict[str, int]
    flushed_messages: int  # messages on disk (handed to the OS, fsynced if configured)
    flushes: int
    failed: str | None  # the I/O error that stopped writing, if any


class Recorder:
    """Writes ``path``; thread-safe and non-blocking for callers. Use :meth:`for_mission`."""

    def __init__(
        self,
        path: str | Path,
        settings: RecorderSettings,
        clock: Clock,
        *,
        config: RoverConfig | None = None,
        metadata: Mapping[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        self.settings = settings
        self._clock = clock
        mount = 0.0 if config is None else math.radians(config.lidar.mount_yaw_deg)
        self._options = EncodeOptions(settings.jpeg_quality, lidar_mount_yaw_rad=mount)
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

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] = open(self.path, "xb")  # noqa: SIM115 - closed by the writer thread
        try:
            self._start(config, metadata)
        except BaseException:
            self._file.close()
            raise
        self._thread = threading.Thread(target=self._run, name="recorder", daemon=True)
        self._thread.start()

    def _start(self, config: RoverConfig | None, metadata: Mapping[str, str] | None) -> None:
        """Header, schemas, channels and the run metadata, before the writer thread starts."""
        self._writer = Writer(
            self._file, chunk_size=self.settings.chunk_size_bytes, compression=CompressionType.ZSTD
        )
        self._writer.start(library=f"rover-fw/{__version__}")
        self._channels: dict[str, int] = {}
        for codec in CODECS:
            self._channels[codec.topic] = self._register(
                codec.topic, codec.schema_name, codec.schema
            )
        for topic, name, schema, _, _ in DERIVED:
            self._channels[topic] = self._register(topic, name, schema)
        run = {
            "version": __version__,
            "started_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            "started_clock_s": repr(self._clock.now()),
            "config": "{}" if config is None else json.dumps(config.model_dump(mode="json")),
            **dict(metadata or {}),
        }
        self._writer.add_metadata(RUN_METADATA, {str(k): str(v) for k, v in run.items()})
        self._flush()

    @classmethod
    def for_mission(
        cls,
        config: RoverConfig,
        clock: Clock,
        *,
        name: str = "mission",
        folder: str | Path | None = None,
        metadata: Mapping[str, str] | None = None,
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
                    return cls(path, config.recorder, clock, config=config, metadata=metadata)
                except FileExistsError:
                    continue
        raise FileExistsError(f"no free recording name for {base / stamp}_{slug}")

    def _register(self, topic: str, name: str, schema: Mapping[str, Any]) -> int:
        text = json.dumps(schema, separators=(",", ":")).encode()
        schema_id = self._writer.register_schema(name, "jsonschema", text)
        return self._writer.register_channel(topic, "json", schema_id)

    # -- callers' side: never blocks ---------------------------------------------
    def record(self, item: object) -> bool:
        """Queue any recorded type; ``False`` when dropped (counted) or not recordable."""
        codec = BY_TYPE.get(type(item))
        if codec is None:
            self.health.error("unknown_type", f"cannot record a {type(item).__name__}")
            return False
        return self._put(codec.topic, item)

    def frame(self, frame: Frame) -> bool:
        return self._put(CAMERA, frame)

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

    def _put(self, topic: str, item: object) -> bool:
        is_frame = topic == CAMERA
        with self._lock:
            if self._closed or self._failed is not None:
                self._dropped[topic] += 1
                return False
            if is_frame and self._pending_frames >= self.settings.max_pending_frames:
                self._dropped[topic] += 1
                return False
            if is_frame:
                self._pending_frames += 1
            self._queued[topic] += 1
        try:
            log_ns = max(round(self._clock.now() * 1e9), 0)
            self._queue.put_nowait((topic, log_ns, item))
        except queue.Full:
            with self._lock:
                self._dropped[topic] += 1
                self._queued[topic] -= 1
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
                    item = self._queue.get(timeout=wait)
                except queue.Empty:
                    item = None
                if item is _CLOSE:
                    break
                if item is not None:
                    self._write(*item)
                if time.monotonic() - last_flush >= interval:
                    self._flush()
                    last_flush = time.monotonic()
        finally:
            self._finish()

    def _write(self, topic: str, log_ns: int, item: Any) -> None:
        if topic == CAMERA:
            with self._lock:
                self._pending_frames -= 1
        if self._failed is not None:
            with self._lock:
                self._dropped[topic] += 1
            return
        messages: list[tuple[str, bytes]] = []
        try:
            codec = BY_TYPE[type(item)]
            messages.append((topic, dumps(codec.encode(item, self._options))))
            for derived_topic, _, _, encode, kind in DERIVED:
                if isinstance(item, kind):
                    messages.append((derived_topic, dumps(encode(item, self._options))))
        except Exception as exc:  # bad input is counted, never raised into a caller
            self.health.error(f"encode_error:{topic}", f"{topic}: {type(exc).__name__}: {exc}")
            with self._lock:
                self._dropped[topic] += 1
            return
        try:
            for t, data in messages:
                stamp = getattr(item, "stamp", None)
                if stamp is None:
                    stamp = getattr(item, "time", 0.0)
                publish_ns = max(round(float(stamp) * 1e9), 0)
                self._writer.add_message(
                    self._channels[t], log_time=log_ns, data=data, publish_time=publish_ns
                )
                with self._lock:
                    self._written[t] += 1
        except OSError as exc:
            self._fail(exc)

    def _flush(self) -> None:
        if self._failed is not None:
            return
        try:
            self._writer.flush()
            if self.settings.fsync:
                os.fsync(self._file.fileno())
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
        """Write what is still queued, then the stats and the footer; close the file."""
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                break
            if item is not _CLOSE:
                self._write(*item)
        try:
            if self._failed is None:
                self._writer.flush()  # the last chunk first, so the stats come after it
                stats = self.stats()
                self._writer.add_metadata(
                    RECORDER_METADATA,
                    {
                        "written": json.dumps(stats.written),
                        "dropped": json.dumps(stats.dropped),
                        "errors": json.dumps(self.health.snapshot()),
                    },
                )
                self._writer.finish()
                self._file.flush()
                if self.settings.fsync:
                    os.fsync(self._file.fileno())
                with self._lock:
                    self._flushed = sum(self._written.values())
        except OSError as exc:
            self._fail(exc)
        finally:
            self._file.close()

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
