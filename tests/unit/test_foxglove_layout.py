"""The shipped Foxglove layouts: up to date, and every topic and message path in them exists."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from support import ManualClock
from support.recordings import mission_items

from rover_fw.config.schema import Recorder as RecorderSettings
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.channels import profile
from rover_fw.runtime.recorder import Recorder

ROOT = Path(__file__).resolve().parents[2]


def _tool() -> Any:
    spec = importlib.util.spec_from_file_location(
        "foxglove_layout", ROOT / "docs" / "tools" / "foxglove_layout.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


TOOL = _tool()


def _paths(layout: dict[str, Any]) -> set[str]:
    """Every message path or topic a panel reads."""
    found: set[str] = set()
    for panel in layout["configById"].values():
        for entry in panel.get("paths", []):
            found.add(entry["value"])
        found |= set(panel.get("topics", {}))
        found |= {panel[k] for k in ("topicToRender", "topicPath") if k in panel}
        found |= {v for v in panel.get("imageMode", {}).values() if isinstance(v, str)}
    return found


def _first_messages(path: Path) -> dict[str, Any]:
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        first: dict[str, Any] = {}
        for schema, channel, message in reader.iter_messages():
            if channel.topic in first:
                continue
            if channel.message_encoding == "json":
                first[channel.topic] = json.loads(message.data)
            else:
                decode = DecoderFactory().decoder_for(channel.message_encoding, schema)
                assert decode is not None
                first[channel.topic] = decode(message.data)
    return first


def _resolve(value: Any, path: str) -> Any:
    for name, index in re.findall(r"\.(\w+)|\[(\d+)\]", path):
        if name:
            value = value[name] if isinstance(value, dict) else getattr(value, name)
        else:
            value = value[int(index)]
    return value


@pytest.mark.parametrize("name", sorted(TOOL.PATHS))
def test_the_layout_is_current_and_its_paths_resolve(tmp_path: Path, name: str) -> None:
    assert TOOL.path_of(name).read_text() == TOOL.text(name), "run docs/tools/foxglove_layout.py"
    settings = RecorderSettings(profile=name, fsync=False, max_pending_frames=1000)
    rec = Recorder(tmp_path / "m.mcap", settings, ManualClock(100.0, 0.001), config=RoverConfig())
    for item in mission_items():
        rec.record(item)
    rec.close()
    messages = _first_messages(rec.path)
    topics = set(profile(name).topics)
    for path in _paths(TOOL.layout(name)):
        topic = next(t for t in sorted(topics, key=len, reverse=True) if path.startswith(t))
        assert topic in messages, path  # a channel with messages
        if path != topic:  # a message path: it names a number or a string
            value = _resolve(messages[topic], path[len(topic) :])
            assert isinstance(value, int | float | str), path
