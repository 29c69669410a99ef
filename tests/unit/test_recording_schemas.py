"""The foxglove profile as Foxglove judges it: official schemas, parser rules, every message."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import pytest
from support import ManualClock
from support.recordings import (
    OFFICIAL,
    check_recording,
    message_problems,
    mission_items,
    parser_problems,
)

from rover_fw.config.schema import Recorder as RecorderSettings
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.channels import foxglove, profile
from rover_fw.runtime.recorder import Recorder

FAST = RecorderSettings(
    flush_interval_s=0.05, fsync=False, chunk_size_bytes=4096, max_pending_frames=1000
)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("schemas") / "mission.mcap"
    rec = Recorder(path, FAST, ManualClock(100.0, step=0.001), config=RoverConfig())
    for item in mission_items():
        assert rec.record(item), item
    rec.close()
    assert rec.health.snapshot() == {} and rec.stats().dropped == {}
    return path


def test_every_message_of_every_channel_passes_the_official_schema_and_the_parser(
    recorded: Path,
) -> None:
    counts = check_recording(recorded)
    assert set(counts) == set(profile("foxglove").topics)  # every channel has messages
    assert counts["/camera"] == counts["/camera/calibration"] == 30
    assert counts["/lidar"] == counts["/odometry"] == counts["/tf"] == 30
    assert counts["/map"] == 1 and counts["/scene"] == 2  # the target, then the look-around
    assert sum(counts.values()) > 250


def test_the_registered_schemas_are_the_official_ones_plus_extra_fields() -> None:
    for topic in foxglove.PROFILE.topics.values():
        schema = json.loads(topic.schema)
        assert parser_problems(schema) == [], topic.topic
        if topic.schema_name.startswith("foxglove."):
            official = json.loads((OFFICIAL / f"{topic.schema_name}.json").read_text())
            assert schema["required"] == official["required"]
            for name, field in official["properties"].items():
                assert schema["properties"][name] == field, (topic.topic, name)


def test_the_bundled_schemas_are_the_ones_the_notice_names() -> None:
    notice = (OFFICIAL / "NOTICE.md").read_text()
    listed = dict(re.findall(r"\| `([\w.]+\.json)` \| `([0-9a-f]{64})` \|", notice))
    files = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in OFFICIAL.glob("*.json")}
    assert listed == files
    assert "MIT" in notice and "@foxglove/schemas" in notice


def test_the_rules_catch_what_foxglove_rejects() -> None:
    """The shapes the issue found in the old recording, each named."""
    old = {
        "type": "object",
        "properties": {
            "ranges": {"type": "array", "items": {"type": ["number", "null"]}},
            "grid": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}},
            "source_stamp": {"type": ["number", "null"]},
            "details": {"type": "object"},
        },
    }
    problems = parser_problems(old)
    assert len(problems) == 4
    assert any("details: an object without properties" in p for p in problems)
    assert message_problems({"a": [1, None], "b": [[1.0]]}) == [
        ".a[1]: null",
        ".b[0]: nested array",
    ]
