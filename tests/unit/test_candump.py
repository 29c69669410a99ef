"""candump logs: the real Viessmann log parses frame for frame; malformed lines name the line."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import can
import pytest

from drivers.esc.candump import CandumpError, parse_line, read_candump

LOG = "can/open3e_viessmann_candump.log"


def test_real_log_parses_every_frame(shared_data: Path) -> None:
    path = shared_data / LOG
    frames = list(read_candump(path))
    lines = [line for line in path.read_text().splitlines() if line.strip()]
    assert len(frames) == len(lines) == 6488
    assert Counter(f.arbitration_id for f in frames) == {0x680: 3245, 0x690: 3243}
    assert all(not f.is_extended_id and f.dlc == 8 and len(f.data) == 8 for f in frames)
    assert all(f.channel == "can0" for f in frames)
    # first and last line, byte for byte
    assert bytes(frames[0].data) == bytes.fromhex("0322010000000000")
    last = lines[-1].split()
    assert frames[-1].arbitration_id == int(last[1], 16)
    assert bytes(frames[-1].data) == bytes.fromhex("".join(last[3:]))


def test_real_log_is_uds_over_iso_tp(shared_data: Path) -> None:
    """What the log really is (PROVENANCE.md): 0x680 asks ReadDataByIdentifier, 0x690 answers."""
    frames = list(read_candump(shared_data / LOG))
    requests = [f for f in frames if f.arbitration_id == 0x680]
    # ISO-TP single frames of 3 bytes: service 0x22 + a 16-bit data identifier
    single = [f for f in requests if f.data[0] == 0x03]
    assert len(single) > 1000
    assert all(f.data[1] == 0x22 for f in single)


@pytest.mark.parametrize(
    ("line", "expect"),
    [
        ("  can0  680   [8]  03 22 01 00 00 00 00 00", (0x680, False, b"\x03\x22\x01\0\0\0\0\0")),
        ("(1436509052.249713)  can0  1F334455   [2]  DE AD", (0x1F334455, True, b"\xde\xad")),
        ("  vcan0  123   [0]", (0x123, False, b"")),
    ],
)
def test_plain_lines(line: str, expect: tuple[int, bool, bytes]) -> None:
    msg = parse_line(line)
    assert msg is not None
    assert (msg.arbitration_id, msg.is_extended_id, bytes(msg.data)) == expect


def test_timestamp_remote_fd_and_error_frames() -> None:
    stamped = parse_line("(12.5)  can0  123   [1]  FF")
    assert stamped is not None and stamped.timestamp == 12.5
    remote = parse_line("  can0  123   [3]  remote request")
    assert remote is not None and remote.is_remote_frame and remote.dlc == 3
    fd = parse_line("  can0  123  [12]  " + " ".join(["AA"] * 12))
    assert fd is not None and fd.is_fd and len(fd.data) == 12
    err = parse_line("  can0  20000040   [8]  00 00 00 00 00 00 00 00   ERRORFRAME")
    assert err is not None and err.is_error_frame and err.arbitration_id == 0x40
    assert parse_line("   ") is None


@pytest.mark.parametrize(
    ("line", "problem"),
    [
        ("can0 680 03 22", "not 'CHANNEL ID [LEN] BYTES'"),
        ("  can0  6800   [8]  00", "4 hex digits"),
        ("  can0  800   [1]  00", "exceeds 11 bits"),
        ("  can0  680   [9]  00 00 00 00 00 00 00 00 00", "not a CAN length"),
        ("  can0  680   [8]  03 22 01", "[8] announced but 3 data bytes"),
        ("  can0  680  [13]  00", "not a CAN length"),
    ],
)
def test_malformed_lines_name_file_and_line(tmp_path: Path, line: str, problem: str) -> None:
    path = tmp_path / "bad.log"
    path.write_text("  can0  680   [1]  00\n" + line + "\n")
    with pytest.raises(CandumpError) as err:
        list(read_candump(path))
    assert err.value.lineno == 2
    assert problem in str(err.value)
    assert f"{path}:2:" in str(err.value)


def test_compact_form_goes_to_python_cans_reader(tmp_path: Path) -> None:
    path = tmp_path / "compact.log"
    path.write_text("(0.100000) vcan0 123#DEADBEEF\n(0.200000) vcan0 12345678#01\n")
    frames = list(read_candump(path))
    assert [(f.arbitration_id, bytes(f.data)) for f in frames] == [
        (0x123, b"\xde\xad\xbe\xef"),
        (0x12345678, b"\x01"),
    ]
    assert frames[1].is_extended_id


def test_parsed_frames_replay_onto_a_virtual_bus(shared_data: Path) -> None:
    frames = list(read_candump(shared_data / LOG))[:200]
    with (
        can.Bus(interface="virtual", channel="candump-replay") as tx,
        can.Bus(interface="virtual", channel="candump-replay") as rx,
    ):
        for frame in frames:
            tx.send(frame)
        got = [rx.recv(1.0) for _ in frames]
    assert [(m.arbitration_id, bytes(m.data)) for m in got if m is not None] == [
        (f.arbitration_id, bytes(f.data)) for f in frames
    ]
