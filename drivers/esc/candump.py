"""Read ``candump`` logs into python-can messages, to replay real traffic onto a bus.

python-can's :class:`can.CanutilsLogReader` reads the ``candump -l``/``-L`` form
(``(1.0) can0 123#DEADBEEF``); plain ``candump can0`` prints another form, which
this module parses::

    [(1436509052.249713)]  can0  680   [8]  03 22 01 00 00 00 00 00
                           can0  12345678   [2]  DE AD
                           can0  123   [0]  remote request
                           can0  123  [12]  00 11 ...        (two digits: CAN FD)

Three hex digits are a standard id, eight an extended one; an id with the error
flag (``0x20000000``) is an error frame. :func:`read_candump` picks the reader from
the first line. A malformed line raises :class:`CandumpError` naming file and line.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import can

CAN_ERR_FLAG = 0x20000000
_LINE = re.compile(
    r"""^\s*
    (?:\((?P<ts>\d+(?:\.\d+)?)\)\s+)?
    (?P<channel>\S+)\s+
    (?P<id>[0-9A-Fa-f]+)\s+
    \[(?P<dlc>\d{1,2})\]
    (?P<rest>.*)$""",
    re.VERBOSE,
)
_COMPACT = re.compile(r"^\s*\(\d+(?:\.\d+)?\)\s+\S+\s+[0-9A-Fa-f]+#")
_BYTE = re.compile(r"^[0-9A-Fa-f]{2}$")
_FD_LENGTHS = frozenset({0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64})


class CandumpError(ValueError):
    """A line that is not a candump frame; the message names the file, line and problem."""

    def __init__(self, source: str, lineno: int, problem: str, line: str) -> None:
        self.source = source
        self.lineno = lineno
        self.problem = problem
        super().__init__(f"{source}:{lineno}: {problem}: {line.strip()!r}")


def parse_line(line: str, source: str = "<candump>", lineno: int = 0) -> can.Message | None:
    """One line of plain ``candump`` output as a message; None for a blank line."""
    if not line.strip():
        return None
    match = _LINE.match(line)
    if match is None:
        raise CandumpError(source, lineno, "not 'CHANNEL ID [LEN] BYTES'", line)
    ident = match["id"]
    if len(ident) == 3:
        extended = False
    elif len(ident) == 8:
        extended = True
    else:
        raise CandumpError(
            source, lineno, f"id {ident!r} has {len(ident)} hex digits, expected 3 or 8", line
        )
    arbitration = int(ident, 16)
    error_frame = extended and bool(arbitration & CAN_ERR_FLAG)
    if error_frame:
        arbitration &= ~CAN_ERR_FLAG
        extended = False
    elif extended and arbitration > 0x1FFFFFFF:
        raise CandumpError(source, lineno, f"extended id {ident} exceeds 29 bits", line)
    elif not extended and arbitration > 0x7FF:
        raise CandumpError(source, lineno, f"standard id {ident} exceeds 11 bits", line)
    fd = len(match["dlc"]) == 2
    length = int(match["dlc"])
    if (fd and length not in _FD_LENGTHS) or (not fd and length > 8):
        raise CandumpError(source, lineno, f"length [{match['dlc']}] is not a CAN length", line)
    words = match["rest"].split()
    remote = words[:2] == ["remote", "request"]
    data = bytearray()
    if not remote:
        for word in words:
            if not _BYTE.match(word):
                break  # trailing text, e.g. candump -e's ERRORFRAME explanation
            data.append(int(word, 16))
        if len(data) != length:
            raise CandumpError(
                source, lineno, f"[{length}] announced but {len(data)} data bytes follow", line
            )
    return can.Message(
        timestamp=float(match["ts"]) if match["ts"] else 0.0,
        arbitration_id=arbitration,
        is_extended_id=extended,
        is_remote_frame=remote,
        is_error_frame=error_frame,
        is_fd=fd,
        dlc=length,
        data=bytes(data) if not remote else None,
        channel=match["channel"],
    )


def _plain(path: Path) -> Iterator[can.Message]:
    with path.open(encoding="ascii", errors="replace") as lines:
        for lineno, line in enumerate(lines, start=1):
            msg = parse_line(line, str(path), lineno)
            if msg is not None:
                yield msg


def read_candump(path: str | Path) -> Iterator[can.Message]:
    """Every frame of a candump log, plain or ``-L`` form (chosen by its first line)."""
    path = Path(path)
    with path.open(encoding="ascii", errors="replace") as lines:
        first = next((line for line in lines if line.strip()), "")
    if _COMPACT.match(first):
        return iter(can.CanutilsLogReader(path))
    return _plain(path)
