"""Hostile input never raises out of the GCS endpoint and is always counted."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from rover_fw.config.schema import Gcs
from rover_fw.runtime.gcs.link import GcsCallbacks, GcsLink
from rover_fw.runtime.gcs.modes import GcsMode
from rover_fw.runtime.gcs.snapshot import TelemetrySnapshot

GOOD = mavlink.MAVLink_manual_control_message(1, 100, 0, 0, 0, 0).pack(
    mavlink.MAVLink(None, 255, 190)
)
floats = st.floats(allow_nan=True, allow_infinity=True, width=32)
int16 = st.integers(-32768, 32767)
FUZZ = settings(max_examples=300, deadline=None)


@pytest.fixture(scope="module")
def link() -> Iterator[GcsLink]:
    """A link that is never started: the test calls its receive path directly."""
    state = {"state": "manual"}

    def request(mode: GcsMode) -> bool:
        return True

    gcs = GcsLink(
        Gcs(endpoint="udpin:127.0.0.1:0"),
        lambda: TelemetrySnapshot(state=state["state"]),
        GcsCallbacks(request, lambda: None, lambda cmd: None),
    )
    yield gcs
    gcs.close()


@FUZZ
@given(st.one_of(st.binary(max_size=600), st.binary(max_size=40).map(lambda b: GOOD[:20] + b)))
def test_random_datagrams_never_raise(link: GcsLink, data: bytes) -> None:
    before = link.health.snapshot()
    msgs = link.transport.feed(data)
    for msg in msgs:
        link._dispatch(msg)
    after = link.health.snapshot()
    assert after.get("handler_error", 0) == before.get("handler_error", 0)
    if data and not msgs:
        faults = ("malformed", "truncated", "unknown_message")
        assert sum(after.get(k, 0) for k in faults) > sum(before.get(k, 0) for k in faults)


@FUZZ
@given(
    st.one_of(
        st.builds(mavlink.MAVLink_manual_control_message, st.integers(0, 255), int16, int16,
                  int16, int16, st.integers(0, 65535)),
        st.builds(mavlink.MAVLink_set_mode_message, st.integers(0, 255), st.integers(0, 255),
                  st.integers(0, 2**32 - 1)),
        st.builds(mavlink.MAVLink_command_long_message, st.integers(0, 255),
                  st.integers(0, 255), st.sampled_from([176, 400, 0, 65535]),
                  st.integers(0, 255), floats, floats, floats, floats, floats, floats, floats),
    )
)  # fmt: skip
def test_any_field_values_are_answered_or_counted(link: GcsLink, msg) -> None:
    buf = msg.pack(mavlink.MAVLink(None, 255, 190))
    (decoded,) = link.transport.feed(buf)
    link._dispatch(decoded)
    assert link.health.snapshot().get("handler_error", 0) == 0, link.health.last_error
