"""Reading a mission recording back as typed records (for replay and the report).

Both profiles are read (docs/recording.md): each channel's schema encoding says which
one wrote it. The file is read front to back in stream mode, so a recording cut short
by a crash (no summary, no footer, a half-written last chunk) yields everything up to the
damage. Damage is a :class:`RecordingError` that names the file and the byte
offset; it is kept in :attr:`Recording.errors` and counted in
:attr:`Recording.health`, and :func:`read_recording` raises it (by default) only
after every readable record has been yielded. A chunk whose CRC fails is skipped
and reading goes on with the next one; a message that does not decode is skipped.
A record of an unknown type is skipped as MCAP asks, but named (``unknown_record``):
the recorder writes none, so in our files it is a damaged opcode. A closed file's
data-section CRC (the recorder writes one) is checked at its DataEnd record
(``data_crc``), which names damage anywhere before it.
"""

from __future__ import annotations

import struct
from collections import Counter
from collections.abc import Callable, Collection, Iterator
from pathlib import Path
from typing import Any, BinaryIO

import zstandard
from mcap.exceptions import EndOfFile, InvalidMagic, McapError, RecordLengthLimitExceeded
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, McapRecord, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk

from hal.interfaces import DeviceHealth
from rover_fw.runtime.channels import (
    RUN_METADATA,
    ReadContext,
    RunMetadata,
    TimeBase,
    Topic,
    profile_for_encoding,
)

#: Everything :func:`read_recording` may yield: Frame, Perception, StateTransition,
#: MotionCommand, WheelCommand, Pose, LaserScan, SupervisorEvent, LogEntry and RunMetadata.
Record = Any


class RecordingError(ValueError):
    """A damaged or unreadable recording; ``offset`` is the byte where the damage starts."""

    def __init__(self, path: Path, offset: int, problem: str) -> None:
        self.path = path
        self.offset = offset
        self.problem = problem
        super().__init__(f"{path}: at byte {offset}: {problem}")


#: the record opcodes MCAP defines; any other is skipped by its reader
KNOWN_OPCODES = frozenset(int(op) for op in Opcode)
#: MCAP's record header: opcode (1 byte) and length (8 bytes)
RECORD_HEADER = 9


class _SkipNamingReader(StreamReader):
    """mcap's stream reader, noting (offset, opcode, length) of each record it skips."""

    def __init__(self, f: BinaryIO, size: int) -> None:
        super().__init__(f, emit_chunks=True, record_size_limit=size, validate_crcs=True)
        self.skipped: list[tuple[int, int, int]] = []

    def _read_record(self, opcode: int, length: int) -> McapRecord | None:
        if opcode not in KNOWN_OPCODES:
            self.skipped.append((self._stream.count - RECORD_HEADER, opcode, length))
        return super()._read_record(opcode, length)


class Recording:
    """One MCAP file; iterate it for its records. ``kinds`` limits what is decoded."""

    def __init__(self, path: str | Path, kinds: Collection[type] | None = None) -> None:
        self.path = Path(path)
        self.kinds = None if kinds is None else frozenset(kinds)
        self.errors: list[RecordingError] = []
        self.health = DeviceHealth()
        self.counts: Counter[str] = Counter()
        self.metadata: dict[str, dict[str, str]] = {}
        self.complete = False  # the footer was reached: the recorder closed the file
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._decoders: dict[int, tuple[Topic, Callable[[bytes], Any]] | None] = {}
        self._context = ReadContext()

    def _error(self, counter: str, offset: int, problem: str) -> None:
        err = RecordingError(self.path, offset, problem)
        self.errors.append(err)
        self.health.error(counter, str(err))

    def __iter__(self) -> Iterator[Record]:
        try:
            size = self.path.stat().st_size
        except OSError as exc:
            self._error("unreadable", 0, f"cannot open: {exc.strerror or exc}")
            return
        if size == 0:
            self._error("truncated", 0, "the file is empty")
            return
        with open(self.path, "rb") as f:
            reader = _SkipNamingReader(f, size)
            records = reader.records
            while True:
                offset = f.tell()
                failure: Exception | None = None
                try:
                    record = next(records, None)
                except Exception as exc:  # mcap raises several types; classify by position
                    record, failure = None, exc
                self._skipped(reader)  # named first: they lie before what stopped the read
                if failure is not None:
                    self._damage(failure, offset, f.tell(), size)
                    return
                if record is None:
                    self.complete = True
                    return
                if isinstance(record, Chunk):
                    yield from self._chunk(record, offset)
                else:
                    yield from self._record(record, offset)

    def _skipped(self, reader: _SkipNamingReader) -> None:
        """Name the records mcap skipped as unknown since the last call."""
        for offset, opcode, length in reader.skipped:
            self._error(
                "unknown_record",
                offset,
                f"record of unknown type {opcode:#04x} ({length} bytes) skipped: the recorder "
                "writes none, so its opcode is damaged and its content lost",
            )
        reader.skipped.clear()

    def _damage(self, exc: Exception, offset: int, position: int, size: int) -> None:
        """Name what stopped the read: a clean end without footer, a cut, or garbage."""
        if isinstance(exc, InvalidMagic) or (offset == 0 and isinstance(exc, struct.error)):
            self._error("not_mcap", offset, "not an MCAP file (bad magic bytes)")
        elif isinstance(exc, CRCValidationError):
            self._error(
                "data_crc",
                offset,
                f"the data section's CRC does not match ({exc}): a record before this "
                "offset is damaged; everything readable was read",
            )
        elif isinstance(exc, EndOfFile) and offset >= size:
            self._error(
                "truncated",
                offset,
                f"no footer: the recorder did not close the file (crash or power loss); "
                f"all {size} bytes were read",
            )
        elif isinstance(exc, EndOfFile | struct.error) or position >= size:
            self._error(
                "truncated",
                offset,
                f"truncated: the file ends inside the record at this offset ({size} bytes in "
                "all); everything before it was read",
            )
        elif isinstance(exc, RecordLengthLimitExceeded):
            self._error(
                "truncated",
                offset,
                f"truncated or corrupt: the record here runs past the end of the file "
                f"({size} bytes): {exc}",
            )
        else:  # McapError, UnicodeDecodeError, ValueError... from garbage bytes
            self._error("corrupt", offset, f"corrupt record: {type(exc).__name__}: {exc}")

    def _chunk(self, chunk: Chunk, offset: int) -> Iterator[Record]:
        try:
            inner = breakup_chunk(chunk, validate_crc=True)
        except (
            CRCValidationError,
            McapError,
            EndOfFile,
            struct.error,
            ValueError,
            zstandard.ZstdError,  # damaged compressed data
        ) as exc:
            self._error("corrupt_chunk", offset, f"chunk skipped: {type(exc).__name__}: {exc}")
            return
        for record in inner:
            yield from self._record(record, offset)

    def _record(self, record: object, offset: int) -> Iterator[Record]:
        if isinstance(record, Schema):
            self._schemas[record.id] = record
        elif isinstance(record, Channel):
            self._channels[record.id] = record
        elif isinstance(record, Metadata):
            self.metadata[record.name] = dict(record.metadata)
            if record.name == RUN_METADATA:
                self._run(dict(record.metadata))
            meta = RunMetadata(record.name, dict(record.metadata))
            if self.kinds is None or RunMetadata in self.kinds:
                self.counts["RunMetadata"] += 1
                yield meta
        elif isinstance(record, Message):
            value = self._message(record, offset)
            if value is not None:
                yield value

    def _run(self, values: dict[str, str]) -> None:
        """The run's time base and perception source, for the ros2 profile's messages."""
        try:
            clock = float(values.get("started_clock_s", "0"))
            wall = int(values.get("started_wall_ns", "0"))
        except ValueError:
            clock, wall = 0.0, 0
        self._context.timebase = TimeBase(clock, wall)
        self._context.perception_source = values.get("perception", "clip")

    def _decoder(self, channel: Channel) -> tuple[Topic, Callable[[bytes], Any]] | None:
        """The channel's topic and decoder, or None for one this firmware does not read back."""
        if channel.id not in self._decoders:
            schema = self._schemas.get(channel.schema_id)
            prof = None if schema is None else profile_for_encoding(schema.encoding)
            topic = None if prof is None else prof.topics.get(channel.topic)
            if topic is None or topic.decode is None or topic.schema_name != schema.name:
                self._decoders[channel.id] = None
            else:
                self._decoders[channel.id] = (topic, prof.deserializer(topic))
        return self._decoders[channel.id]

    def _message(self, message: Message, offset: int) -> Record | None:
        channel = self._channels.get(message.channel_id)
        if channel is None:
            self._error(
                "unknown_channel", offset, f"message on unknown channel {message.channel_id}"
            )
            return None
        found = self._decoder(channel)
        if found is None:  # a derived channel (/tf, /map...) or one from a newer recorder
            self.counts[f"skipped:{channel.topic}"] += 1
            return None
        topic, deserialize = found
        if self.kinds is not None and topic.kind not in self.kinds:
            return None
        self._context.publish_ns = message.publish_time
        self._context.sequence = message.sequence
        try:
            value = topic.decode(deserialize(message.data), self._context)  # type: ignore[misc]
        except Exception as exc:  # any malformed message is skipped, named and counted
            self._error(
                "undecodable_message",
                offset,
                f"{channel.topic} message (log time {message.log_time} ns) skipped: "
                f"{type(exc).__name__}: {exc}",
            )
            return None
        if value is None:  # a part of the next record (the ros2 odometer)
            return None
        self.counts[type(value).__name__] += 1
        return value


def read_recording(
    path: str | Path, *, kinds: Collection[type] | None = None, strict: bool = True
) -> Iterator[Record]:
    """Yield the typed records of ``path`` in file order (see the module docstring).

    With ``strict`` (the default) damage raises a :class:`RecordingError` once every
    readable record has been yielded; without, use :class:`Recording` to see the errors.
    """
    recording = Recording(path, kinds)
    yield from recording
    if strict and recording.errors:
        first = recording.errors[0]
        more = len(recording.errors) - 1
        tail = f" (and {more} more problem{'s' if more != 1 else ''})" if more else ""
        raise RecordingError(first.path, first.offset, first.problem + tail)
