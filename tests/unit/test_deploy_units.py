"""The system files of a release: units systemd accepts, rules, user, groups by device."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from support.systemd import verify_units

from rover_fw.config import RoverConfig, load_config_text
from rover_fw.deploy.layout import CAN_SERVICE, SERVICE, Layout, device_groups, with_port
from rover_fw.deploy.system_files import (
    MODULES,
    SYSUSERS,
    UDEV_RULES,
    UNIT_DIR,
    TargetTextError,
    render,
    udev_rules,
)

TARGET = "a brown teddy bear"


def _layout(tmp_path: Path) -> Layout:
    """A prefix whose current release has an executable rover-fw (verify checks ExecStart)."""
    prefix = tmp_path / "opt"
    binary = prefix / "releases" / "r1" / "venv" / "bin" / "rover-fw"
    binary.parent.mkdir(parents=True)
    binary.write_text("#!/bin/sh\n")
    binary.chmod(0o755)
    (prefix / "current").symlink_to("releases/r1")
    return Layout(prefix, tmp_path / "root")


def _write(files: dict[Path, str], folder: Path) -> list[Path]:
    out = []
    for path, text in files.items():
        dest = folder / path.name
        dest.write_text(text)
        out.append(dest)
    return out


def test_the_default_rover_gets_the_service_the_can_unit_and_rules(tmp_path: Path) -> None:
    files = render(RoverConfig(), _layout(tmp_path), TARGET)
    assert set(files) == {
        UNIT_DIR / SERVICE,
        UNIT_DIR / CAN_SERVICE,
        UDEV_RULES,
        SYSUSERS,
        MODULES,
    }
    service = files[UNIT_DIR / SERVICE]
    for line in (
        "Type=notify",
        "WatchdogSec=3",
        "Restart=on-failure",
        "RestartPreventExitStatus=1",
        "User=rover-fw",
        "SupplementaryGroups=dialout video",
        f"Wants={CAN_SERVICE}",
        f'Environment="ROVER_TARGET={TARGET}"',
        "KillSignal=SIGINT",
        "Nice=-10",
        "CPUWeight=1000",
        "ProtectSystem=strict",
    ):
        assert line in service.splitlines(), line
    assert "--target ${ROVER_TARGET}" in service
    can = files[UNIT_DIR / CAN_SERVICE]
    assert "ExecStart=ip link set can0 type can bitrate 1000000 restart-ms 100" in can
    assert "BindsTo=sys-subsystem-net-devices-can0.device" in can
    assert files[SYSUSERS].splitlines()[-1] == 'u rover-fw - "rover-fw firmware" /var/lib/rover-fw'


def test_systemd_accepts_the_generated_units(tmp_path: Path) -> None:
    if shutil.which("ip") is None:
        pytest.skip("the CAN unit runs `ip` (iproute2), not installed here")
    config = load_config_text("deploy: {can_bitrate: 500000, watchdog_s: 2.5}\n")
    files = render(config, _layout(tmp_path), 'a "quoted" 100% bear')
    units = _write({p: t for p, t in files.items() if p.suffix == ".service"}, tmp_path)
    assert len(units) == 2
    assert verify_units(units) == ""


def test_verify_does_catch_a_broken_unit(tmp_path: Path) -> None:
    files = render(RoverConfig(), _layout(tmp_path), TARGET)
    text = files[UNIT_DIR / SERVICE].replace("Type=notify", "Type=notifyy")
    broken = tmp_path / SERVICE
    broken.write_text(text.replace("ProtectSystem=strict", "ProtectSystem=sometimes"))
    complaint = verify_units([broken])
    assert "notifyy" in complaint and "sometimes" in complaint


def test_a_rover_on_virtual_buses_gets_no_can_unit_and_fewer_groups(tmp_path: Path) -> None:
    config = load_config_text(
        "devices: {esc: 'dronecan:virtual:bus0', fc: 'mavlink:udpin:127.0.0.1:14550',"
        " camera: 'opencv:run.mp4', lidar: null}\n"
        "supervisor: {require_lidar: false}\npipeline: {device: cpu}\n"
        "deploy: {fc_usb: [], lidar_usb: [], extra_groups: [plugdev]}\n"
    )
    assert device_groups(config) == ("plugdev",)
    files = render(config, _layout(tmp_path), TARGET)
    assert set(files) == {UNIT_DIR / SERVICE, SYSUSERS}
    assert "Wants=" not in files[UNIT_DIR / SERVICE]


def test_udev_rules_match_vendor_product_and_serial() -> None:
    config = load_config_text(
        "deploy: {fc_usb: ['2dae:*'], lidar_usb: ['10c4:ea60:0001', '1a86:7523']}\n"
    )
    rules = udev_rules(config.deploy).splitlines()[1:]
    assert rules[0].startswith('SUBSYSTEM=="tty", ATTRS{idVendor}=="2dae", ENV{')
    assert 'SYMLINK+="rover-fc"' in rules[0] and "idProduct" not in rules[0]
    assert 'ATTRS{idProduct}=="ea60", ATTRS{serial}=="0001"' in rules[1]
    assert all('SYMLINK+="rover-lidar", GROUP="dialout", MODE="0660"' in r for r in rules[1:])
    assert udev_rules(load_config_text("deploy: {fc_usb: [], lidar_usb: []}\n").deploy) is None


def test_bad_usb_ids_and_targets_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="VENDOR:PRODUCT"):
        load_config_text("deploy: {fc_usb: ['2DAE:1016']}\n")
    with pytest.raises(TargetTextError):
        render(RoverConfig(), _layout(tmp_path), "line\nbreak")


def test_escaped_target_reads_back_as_given(tmp_path: Path) -> None:
    service = render(RoverConfig(), _layout(tmp_path), 'a "big" 100% \\ bear')[UNIT_DIR / SERVICE]
    assert 'Environment="ROVER_TARGET=a \\"big\\" 100%% \\\\ bear"' in service


def test_serial_device_strings_take_the_stable_names() -> None:
    port = Path("/dev/rover-fc")
    assert with_port("fc", "mavlink:/dev/ttyACM0:921600", port) == "mavlink:/dev/rover-fc:921600"
    lidar = Path("/dev/rover-lidar")
    assert with_port("lidar", "lds2d:RPLIDAR_A1:/dev/ttyUSB1:115200", lidar) == (
        "lds2d:RPLIDAR_A1:/dev/rover-lidar:115200"
    )
