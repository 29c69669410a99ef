"""The system files of a release: systemd units, udev rules, the service user, CAN modules.

Rendered from the release's rover config alone (pure text, no I/O), stored inside the
release and copied under the layout's root when it is activated, so a rollback puts
back exactly the files that went with the old release.
"""

from __future__ import annotations

from pathlib import Path

from rover_fw.config.schema import Deploy, RoverConfig
from rover_fw.deploy.layout import (
    CAN_SERVICE,
    MISSIONS_DIR,
    SERVICE,
    STABLE_PORTS,
    STATE_DIR,
    Layout,
    device_groups,
    socketcan_channel,
)

UNIT_DIR = Path("/etc/systemd/system")
UDEV_RULES = Path("/etc/udev/rules.d/70-rover-fw.rules")
SYSUSERS = Path("/etc/sysusers.d/rover-fw.conf")
MODULES = Path("/etc/modules-load.d/rover-fw.conf")
HEADER = (
    "# Written by `rover-fw install` (docs/deploying.md); an install or --rollback rewrites it."
)


class TargetTextError(ValueError):
    """A mission target that cannot be written into the unit."""


def _unit_value(text: str) -> str:
    """``text`` inside a double-quoted unit-file value: backslash, quote and % escaped."""
    if not text.strip() or any(ord(c) < 32 or ord(c) == 127 for c in text):
        raise TargetTextError(f"mission target {text!r}: must be non-empty, one line, printable")
    return text.replace("\\", "\\\\").replace('"', '\\"').replace("%", "%%")


def service_unit(config: RoverConfig, layout: Layout, target: str) -> str:
    """The firmware's service: one mission per start, watchdog fed by the control loop."""
    deploy = config.deploy
    bin_ = layout.current / "venv" / "bin" / "rover-fw"
    conf = layout.current / "rover.yaml"
    can = socketcan_channel(config.devices)
    after = f"{CAN_SERVICE} network.target" if can else "network.target"
    wants = f"Wants={CAN_SERVICE}\n" if can else ""
    groups = " ".join(device_groups(config))
    return f"""{HEADER}
[Unit]
Description=rover-fw: VL-Explore rover firmware (one mission per start)
{wants}After={after}
StartLimitIntervalSec=300
StartLimitBurst=5

[Service]
Type=notify
NotifyAccess=main
WatchdogSec={deploy.watchdog_s:g}
TimeoutStartSec=180
User={deploy.user}
Group={deploy.user}
SupplementaryGroups={groups}
Environment="ROVER_TARGET={_unit_value(target)}"
Environment=PYTHONUNBUFFERED=1
StateDirectory={STATE_DIR.name}
WorkingDirectory={STATE_DIR}
ExecStartPre=-{bin_} recordings prune --config {conf} {MISSIONS_DIR}
ExecStart={bin_} run --config {conf} --target ${{ROVER_TARGET}}
# exit 1 is a mission that ended unsuccessfully: not a crash, so not restarted
Restart=on-failure
RestartSec=5
RestartPreventExitStatus=1
# SIGINT stops the mission through its clean path: zero throttle on the bus, report written
KillSignal=SIGINT
# the control loop and the supervisor must win the CPU against every other process on the
# rover: a starved loop ticks late, its halts come late, and the rover holds
# (docs/reliability.md, "Load"). Nice for processes beside it, CPUWeight (default 100)
# for other services and sessions under cgroup v2.
Nice=-10
CPUWeight=1000
TimeoutStopSec=15
NoNewPrivileges=yes
ProtectSystem=strict
ProtectHome=yes
PrivateTmp=yes
ProtectKernelTunables=yes
ProtectKernelModules=yes
ProtectControlGroups=yes
RestrictAddressFamilies=AF_UNIX AF_INET AF_INET6 AF_CAN AF_NETLINK

[Install]
WantedBy=multi-user.target
"""


def can_unit(channel: str, deploy: Deploy) -> str:
    """Brings ``channel`` up at the configured bitrate whenever the interface appears.

    An ``ip link`` oneshot rather than a systemd-networkd ``.network``: Jetson images
    run NetworkManager, and this works whichever manager (if any) is active.
    """
    device = f"sys-subsystem-net-devices-{channel}.device"
    ip = f"ip link set {channel}"
    return f"""{HEADER}
[Unit]
Description=rover-fw: CAN bus {channel} at {deploy.can_bitrate} bit/s
BindsTo={device}
After={device}

[Service]
Type=oneshot
RemainAfterExit=yes
ExecStartPre=-{ip} down
ExecStart={ip} type can bitrate {deploy.can_bitrate} restart-ms {deploy.can_restart_ms}
ExecStart={ip} up
ExecStop={ip} down

[Install]
WantedBy={device}
"""


def _udev_rule(usb_id: str, link: Path) -> str:
    vendor, product, *serial = usb_id.split(":", 2)
    match = [
        'SUBSYSTEM=="tty"',
        f'ATTRS{{idVendor}}=="{vendor}"',
        *([] if product == "*" else [f'ATTRS{{idProduct}}=="{product}"']),
        *(f'ATTRS{{serial}}=="{s}"' for s in serial),
        # composite autopilots (ArduPilot: MAVLink on 00, a second port on 02): the first
        'ENV{ID_USB_INTERFACE_NUM}=="00"',
    ]
    return ", ".join([*match, f'SYMLINK+="{link.name}"', 'GROUP="dialout"', 'MODE="0660"'])


def udev_rules(deploy: Deploy) -> str | None:
    """Stable names for the FC and LiDAR serial devices (USB ports enumerate in any order)."""
    lines = [
        _udev_rule(usb_id, STABLE_PORTS[kind])
        for kind, ids in (("fc", deploy.fc_usb), ("lidar", deploy.lidar_usb))
        for usb_id in ids
    ]
    return "\n".join([HEADER, *lines]) + "\n" if lines else None


def sysusers(deploy: Deploy) -> str:
    """The service's system user (no login, home = the state directory)."""
    return f'{HEADER}\nu {deploy.user} - "rover-fw firmware" {STATE_DIR}\n'


def render(config: RoverConfig, layout: Layout, target: str) -> dict[Path, str]:
    """Every system file of a release, by its path on the rover."""
    files = {
        UNIT_DIR / SERVICE: service_unit(config, layout, target),
        SYSUSERS: sysusers(config.deploy),
    }
    rules = udev_rules(config.deploy)
    if rules is not None:
        files[UDEV_RULES] = rules
    channel = socketcan_channel(config.devices)
    if channel is not None:
        files[UNIT_DIR / CAN_SERVICE] = can_unit(channel, config.deploy)
        files[MODULES] = f"{HEADER}\ncan\ncan_raw\n"
    return files
