"""MCAP files into the recording reader and the replay: random bytes and damaged recordings.

Seeds are real recordings written by the recorder, one per profile (foxglove JSON,
ros2 CDR), of a short mission with every recorded type (``support.recordings``), in
small chunks so damage lands in many places. A damaged file must read
back as far as it can with every problem named and counted, ``read_recording`` may
raise only ``RecordingError``, and a replay of it must finish.

Two reader defects were found here and fixed (docs/reliability.md, R1 and R2): a
chunk whose zstd data is damaged raised ``ZstdError`` out of the iteration, and a
chunk whose opcode byte is damaged was skipped without a word. Each exact case has
its own test below.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
from support import ManualClock, ScriptedPerception, perception
from support.fuzzing import FUZZ, mutated
from support.recordings import mission_items

from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.recorder import Recorder
from rover_fw.runtime.recording_reader import Recording, RecordingError, read_recording
from rover_fw.runtime.replay import recorded_config, replay

pytestmark = pytest.mark.fuzz

PROFILES = ("foxglove", "ros2")


def _record(folder: Path, profile: str) -> Path:
    """A short mission with every recorded type, written by the recorder in small chunks."""
    config = RoverConfig.model_validate(
        {"recorder": {"folder": str(folder), "profile": profile, "chunk_size_bytes": 2048}}
    )
    rec = Recorder.for_mission(config, ManualClock(100.0, step=0.001), name=profile)
    for item in mission_items(ticks=6):
        rec.record(item)
    path = rec.path
    rec.close()
    return path


@pytest.fixture(scope="module")
def seeds(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[bytes, int]]:
    """Each profile's recording and how many records it reads back intact."""
    out = {}
    for profile in PROFILES:
        path = _record(tmp_path_factory.mktemp(profile), profile)
        recording = Recording(path)
        count = sum(1 for _ in recording)
        assert recording.complete and not recording.errors
        out[profile] = (path.read_bytes(), count)
    return out


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("damaged")


def _files(seeds: dict[str, tuple[bytes, int]]) -> st.SearchStrategy[tuple[bytes, int]]:
    """(file bytes, records the intact seed holds, 0 for junk)."""
    damaged = st.sampled_from(PROFILES).flatmap(
        lambda p: mutated(st.just(seeds[p][0])).map(lambda b: (b, seeds[p][1]))
    )
    magic = seeds[PROFILES[0]][0][:8]
    junk = st.binary(max_size=2048).map(lambda b: (b, 0))
    headed = st.binary(max_size=2048).map(lambda b: (magic + b, 0))
    return damaged | junk | headed


def _read(path: Path) -> tuple[Recording, list[object]]:
    recording = Recording(path)
    return recording, list(recording)


@pytest.mark.filterwarnings("ignore:Generating overly large repr")  # a failing 70 kB file
@FUZZ
@given(st.data())
def test_any_file_reads_back_with_its_damage_named_and_replays(
    seeds: dict[str, tuple[bytes, int]], folder: Path, data: st.DataObject
) -> None:
    raw, _ = data.draw(_files(seeds))
    path = folder / "fuzz.mcap"
    path.write_bytes(raw)
    recording, _ = _read(path)
    assert bool(recording.errors) == bool(recording.health.snapshot())
    try:
        list(read_recording(path))
    except RecordingError as exc:
        assert str(path) in str(exc)
    with contextlib.suppress(ValueError):  # no or damaged run metadata (ValidationError too)
        recorded_config(path)
    result = replay(path, RoverConfig(), ScriptedPerception(lambda f: perception(f.stamp)))
    assert result.errors == [str(e) for e in recording.errors]


@FUZZ
@given(st.data())
def test_nothing_is_lost_without_an_error(
    seeds: dict[str, tuple[bytes, int]], folder: Path, data: st.DataObject
) -> None:
    profile = data.draw(st.sampled_from(PROFILES))
    raw, count = seeds[profile]
    path = folder / "lost.mcap"
    path.write_bytes(data.draw(mutated(st.just(raw))))
    recording, records = _read(path)
    if len(records) < count:
        assert recording.errors, f"{count - len(records)} records lost, no error"


def _chunks(raw: bytes, path: Path) -> Iterator[tuple[int, Chunk]]:
    """Offset and record of each chunk in the recording ``raw`` (written to ``path``)."""
    path.write_bytes(raw)
    with path.open("rb") as f:
        records = StreamReader(f, emit_chunks=True).records
        while True:
            offset = f.tell()
            record = next(records, None)
            if record is None:
                return
            if isinstance(record, Chunk):
                yield offset, record


def test_a_chunk_with_damaged_compressed_data_is_skipped_and_named(
    seeds: dict[str, tuple[bytes, int]], folder: Path
) -> None:
    raw, count = seeds["foxglove"]
    offset, chunk = list(_chunks(raw, folder / "seed.mcap"))[1]
    # opcode, length, start, end, size, crc, compression (length-prefixed), records length
    data_at = offset + 1 + 8 * 4 + 4 + 4 + len(chunk.compression) + 8
    damaged = bytearray(raw)
    for i in range(data_at + 20, data_at + 40):
        damaged[i] ^= 0xFF
    path = folder / "zstd.mcap"
    path.write_bytes(damaged)
    recording, records = _read(path)
    assert 0 < len(records) < count
    assert recording.health.snapshot().get("corrupt_chunk") == 1


def test_a_chunk_whose_opcode_is_damaged_is_not_lost_silently(
    seeds: dict[str, tuple[bytes, int]], folder: Path
) -> None:
    raw, count = seeds["foxglove"]
    chunks = [offset for offset, _ in _chunks(raw, folder / "seed.mcap")]
    damaged = bytearray(raw)
    damaged[chunks[1]] = 0x7F  # an opcode MCAP readers must skip
    path = folder / "opcode.mcap"
    path.write_bytes(damaged)
    recording, records = _read(path)
    assert len(records) < count
    # named where it is, and again by the data CRC at the end of the closed file
    assert recording.health.snapshot() == {"unknown_record": 1, "data_crc": 1}
    assert recording.errors[0].offset == chunks[1]
    before = folder / "before.mcap"
    before.write_bytes(raw[: chunks[1]])
    assert len(records) > len(_read(before)[1]) > 0  # all before it, and what follows it

    crashed = folder / "opcode-crashed.mcap"  # no DataEnd: the opcode alone names it
    crashed.write_bytes(damaged[: chunks[3]])
    recording, _ = _read(crashed)
    assert recording.health.snapshot() == {"unknown_record": 1, "truncated": 1}
