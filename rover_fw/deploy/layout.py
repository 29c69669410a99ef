"""Where a deployed rover keeps its releases, system files and state, and what it wires.

A prefix (``/opt/rover-fw``) holds ``releases/ID`` (venv, config, models and the system
files generated for it), ``current`` and ``previous`` (symlinks to releases) and the
record of what the install wrote outside it. System files go under ``root`` (``/`` on
the rover; a scratch folder in tests, so nothing touches this machine's ``/etc``).
"""

from __future__ import annotations

import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from hal.registry import parse_device
from rover_fw.config.gcs_endpoint import parse_endpoint
from rover_fw.config.schema import Devices, RoverConfig

DEFAULT_PREFIX = Path("/opt/rover-fw")
#: the unit's StateDirectory=rover-fw: the service user's home, working directory and caches
STATE_DIR = Path("/var/lib/rover-fw")
#: where ``rover-fw run`` puts mission folders (its default ``--out`` is ``out/``)
MISSIONS_DIR = STATE_DIR / "out"
TEXT_CACHE_DIR = STATE_DIR / "text-embeddings"
SERVICE = "rover-fw.service"
CAN_SERVICE = "rover-fw-can.service"
#: the names the udev rules give the serial devices matched by deploy.fc_usb / lidar_usb
STABLE_PORTS = {"fc": Path("/dev/rover-fc"), "lidar": Path("/dev/rover-lidar")}
#: unit files take paths verbatim: no whitespace, quotes, specifiers or escapes
_SAFE_PATH = re.compile(r"/[A-Za-z0-9._+@/-]*")


class LayoutError(ValueError):
    """A prefix or root that cannot be written into unit files or is not absolute."""


@dataclass(frozen=True)
class Layout:
    prefix: Path = DEFAULT_PREFIX
    root: Path = Path("/")

    def __post_init__(self) -> None:
        for what, path in (("prefix", self.prefix), ("root", self.root)):
            if not _SAFE_PATH.fullmatch(str(path)):
                raise LayoutError(
                    f"--{what} {path}: must be an absolute path of letters, digits and ._+@-"
                )

    @property
    def releases(self) -> Path:
        return self.prefix / "releases"

    @property
    def current(self) -> Path:
        return self.prefix / "current"

    @property
    def previous(self) -> Path:
        return self.prefix / "previous"

    @property
    def record(self) -> Path:
        """JSON list of what the install wrote under ``root``, for uninstall and rollback."""
        return self.prefix / "installed.json"

    def release(self, name: str) -> Path:
        return self.releases / name

    def on_disk(self, system_path: Path) -> Path:
        """Where the system path ``/etc/...`` lies under this layout's root."""
        return self.root / system_path.relative_to("/")

    @property
    def live(self) -> bool:
        """True on the rover itself: root is /, we are root and systemd runs the machine."""
        return self.root == Path("/") and os.geteuid() == 0 and Path("/run/systemd/system").is_dir()


def running_release() -> Path | None:
    """The release (``PREFIX/releases/ID``) whose venv runs this process, if it is one."""
    release = Path(sys.prefix).resolve().parent
    return (
        release
        if release.parent.name == "releases" and (release / "rover.yaml").is_file()
        else None
    )


def socketcan_channel(devices: Devices) -> str | None:
    """The kernel CAN interface the ESC string names (``can0``), or None for other buses."""
    spec = parse_device("esc", devices.esc)
    return str(spec.args["channel"]) if spec.args["interface"] == "socketcan" else None


def serial_port(kind: str, text: str | None) -> str | None:
    """The serial device of an ``fc`` or ``lidar`` string, or None when it is not serial."""
    if text is None:
        return None
    args = parse_device(kind, text).args
    if kind == "fc":
        return str(args["device"]) if args["transport"] == "serial" else None
    return str(args["port"])


def with_port(kind: str, text: str, port: Path) -> str:
    """``text`` with its serial device replaced by ``port``, everything else kept."""
    spec = parse_device(kind, text)
    _, sep, query = text.partition("?")
    args = spec.args
    if kind == "fc":
        body = f"mavlink:{port}:{args['baud']}"
    else:
        body = f"lds2d:{args['model']}:{port}" + (f":{args['baud']}" if "baud" in args else "")
    return body + sep + query


def device_groups(config: RoverConfig) -> tuple[str, ...]:
    """The supplementary groups the service needs for the configured devices, and no more.

    Serial ports (FC, LiDAR, a serial GCS link) are group ``dialout`` on Debian and
    Ubuntu; V4L2 cameras, and the GPU device nodes of a Jetson (``/dev/nvhost-*``), ``video``.
    """
    dev = config.devices
    groups = set(config.deploy.extra_groups)
    gcs = config.gcs.endpoint
    if (
        serial_port("fc", dev.fc)
        or dev.lidar is not None
        or (gcs is not None and parse_endpoint(gcs).kind == "serial")
    ):
        groups.add("dialout")
    camera = parse_device("camera", dev.camera)
    if camera.args.get("api") == "device" or config.pipeline.device != "cpu":
        groups.add("video")
    return tuple(sorted(groups))
