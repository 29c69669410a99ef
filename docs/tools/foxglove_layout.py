"""Writes the Foxglove / Lichtblick layouts of docs/recording.md, one per recording profile.

    .venv/bin/python docs/tools/foxglove_layout.py

The layouts are in the layout JSON that Foxglove and Lichtblick import ("Import from
file..."): ``configById`` (one entry per panel) and ``layout`` (the split tree). Both
show the same panels; the message paths differ because the profiles' messages do.
``tests/unit/test_foxglove_layout.py`` keeps the files equal to what this writes and
resolves every topic and message path against a recording of that profile.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

OUT = Path(__file__).resolve().parents[1] / "foxglove"

#: per profile: (plotted perception paths, command paths, state path)
PATHS: dict[str, dict[str, list[tuple[str, str]]]] = {
    "foxglove": {
        "perception": [
            ("/perception.navigability[1]", "navigability near centre"),
            ("/perception.navigability[4]", "navigability far centre"),
            ("/perception.target[1]", "target near centre"),
            ("/perception.familiarity[1]", "familiarity near centre"),
        ],
        "commands": [
            ("/command/motion.vx", "vx [m/s]"),
            ("/command/motion.yaw_rate", "yaw rate [rad/s]"),
            ("/command/wheel.throttle[0]", "throttle FL"),
            ("/command/wheel.throttle[1]", "throttle FR"),
        ],
        "state": [("/state.dest", "mission state"), ("/supervisor/events.check", "supervisor")],
    },
    "ros2": {
        "perception": [
            ("/perception.data[1]", "navigability near centre"),
            ("/perception.data[4]", "navigability far centre"),
            ("/perception.data[7]", "target near centre"),
            ("/perception.data[13]", "familiarity near centre"),
        ],
        "commands": [
            ("/command/motion.twist.linear.x", "vx [m/s]"),
            ("/command/motion.twist.angular.z", "yaw rate [rad/s]"),
            ("/command/wheel.effort[0]", "throttle FL"),
            ("/command/wheel.effort[1]", "throttle FR"),
        ],
        "state": [
            ("/state.status[0].message", "mission state"),
            ("/supervisor/events.status[0].name", "supervisor"),
        ],
    },
}


def _three_d() -> dict[str, Any]:
    return {
        "cameraState": {
            "distance": 14.0,
            "perspective": True,
            "phi": 40.0,
            "thetaOffset": 90.0,
            "target": [0, 0, 0],
            "targetOffset": [0, 0, 0],
            "targetOrientation": [0, 0, 0, 1],
            "fovy": 45,
            "near": 0.5,
            "far": 5000,
        },
        "followMode": "follow-position",
        "followTf": "base_link",
        "scene": {"backgroundColor": "#202428", "labelScaleFactor": 1},
        "transforms": {"showLabel": False, "editable": False},
        "topics": {
            "/map": {
                "visible": True,
                "colorField": "occupancy",
                "colorMode": "gradient",
                "gradient": ["#e8e8e8ff", "#202020ff"],
                "minValue": 0,
                "maxValue": 100,
            },
            "/lidar": {"visible": True, "pointSize": 5, "colorField": "range"},
            "/trajectory": {"visible": True, "type": "line", "lineWidth": 0.04},
            "/odometry": {"visible": True, "type": "arrow"},
            "/scene": {"visible": True},
        },
        "layers": {
            "grid": {"layerId": "foxglove.Grid", "visible": True, "frameLocked": True, "size": 20},
        },
        "imageMode": {},
    }


def _plot(title: str, paths: list[tuple[str, str]]) -> dict[str, Any]:
    return {
        "title": title,
        "paths": [
            {"value": value, "label": label, "enabled": True, "timestampMethod": "receiveTime"}
            for value, label in paths
        ],
        "showLegend": True,
        "legendDisplay": "floating",
        "xAxisVal": "timestamp",
    }


def layout(profile: str) -> dict[str, Any]:
    """The layout of ``profile``: 3D, camera, plots, state transitions, log, raw events."""
    paths = PATHS[profile]
    config = {
        "3D!rover": _three_d(),
        "Image!camera": {
            "imageMode": {"imageTopic": "/camera", "calibrationTopic": "/camera/calibration"},
            "topics": {"/scene": {"visible": False}},
        },
        "Plot!perception": _plot("perception (tile scores)", paths["perception"]),
        "Plot!commands": _plot("commands", paths["commands"]),
        "StateTransitions!state": {
            "paths": [
                {"value": value, "label": label, "timestampMethod": "receiveTime"}
                for value, label in paths["state"]
            ],
            "isSynced": True,
        },
        "RosOut!log": {"searchTerms": [], "minLogLevel": 1, "topicToRender": "/log"},
        "RawMessages!events": {"topicPath": "/supervisor/events", "diffEnabled": False},
    }
    tree = {
        "direction": "row",
        "splitPercentage": 55,
        "first": {
            "direction": "column",
            "splitPercentage": 65,
            "first": "3D!rover",
            "second": "StateTransitions!state",
        },
        "second": {
            "direction": "column",
            "splitPercentage": 40,
            "first": {
                "direction": "row",
                "splitPercentage": 55,
                "first": "Image!camera",
                "second": "RawMessages!events",
            },
            "second": {
                "direction": "column",
                "splitPercentage": 66,
                "first": {
                    "direction": "row",
                    "first": "Plot!perception",
                    "second": "Plot!commands",
                },
                "second": "RosOut!log",
            },
        },
    }
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": tree,
    }


def text(profile: str) -> str:
    return json.dumps(layout(profile), indent=2) + "\n"


def path_of(profile: str) -> Path:
    return OUT / (
        "rover-fw.layout.json" if profile == "foxglove" else f"rover-fw-{profile}.layout.json"
    )


def main() -> None:
    OUT.mkdir(exist_ok=True)
    for profile in PATHS:
        path_of(profile).write_text(text(profile))
        print(f"wrote {path_of(profile)}")


if __name__ == "__main__":
    main()
