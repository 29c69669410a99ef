"""Install, update (gated by the doctor), rollback and uninstall on fake bundles and releases.

The venv that install.sh builds is stood in for by an executable file; everything else
is the real code writing into a scratch prefix and root (never this machine's /etc).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import yaml

from rover_fw.config import load_config
from rover_fw.deploy.install import (
    BIN_LINK,
    VENV_DONE,
    Host,
    InstallError,
    install,
    rollback,
    uninstall,
)
from rover_fw.deploy.layout import CAN_SERVICE, SERVICE, STATE_DIR, TEXT_CACHE_DIR, Layout

ROVER_YAML = "prompts: {target_text: a brown teddy bear}\nlimits: {throttle_cap: 0.1}\n"


def fake_bundle(tmp_path: Path, layout: Layout, release: str, config: str = ROVER_YAML) -> Path:
    bundle = tmp_path / f"bundle-{release}"
    (bundle / "config").mkdir(parents=True)
    (bundle / "config" / "rover.yaml").write_text(config)
    (bundle / "models").mkdir()
    (bundle / "models" / "visual.onnx").write_bytes(b"onnx")
    (bundle / "prompt-cache").mkdir()
    (bundle / "prompt-cache" / "abc.npz").write_bytes(b"npz")
    manifest = {
        "release": release,
        "version": "0.1.0",
        "arch": os.uname().machine,
        "python": "3.11",
        "models": ["visual.onnx"],
    }
    (bundle / "bundle.json").write_text(json.dumps(manifest))
    venv = layout.release(release) / "venv"
    (venv / "bin").mkdir(parents=True)
    (venv / "bin" / "rover-fw").write_text("#!/bin/sh\n")
    (venv / VENV_DONE).touch()
    return bundle


@pytest.fixture
def layout(tmp_path: Path) -> Layout:
    return Layout(tmp_path / "opt" / "rover-fw", tmp_path / "root")


@pytest.fixture
def host() -> Host:
    return Host(live=False, echo=lambda line: None)


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file() or p.is_symlink()}


def test_first_install_writes_the_release_and_the_system_files(
    tmp_path: Path, layout: Layout, host: Host
) -> None:
    said: list[str] = []
    outcome = install(
        fake_bundle(tmp_path, layout, "r1"),
        layout,
        Host(False, said.append),
        target=None,
        doctor=lambda config: True,
    )
    assert outcome.started and layout.current.resolve() == layout.release("r1")
    assert "(not the live system) would run: systemctl restart rover-fw.service" in said
    assert _files(layout.root) == {
        "etc/systemd/system/rover-fw.service",
        f"etc/systemd/system/{CAN_SERVICE}",
        "etc/udev/rules.d/70-rover-fw.rules",
        "etc/sysusers.d/rover-fw.conf",
        "etc/modules-load.d/rover-fw.conf",
        "usr/local/bin/rover-fw",
        "var/lib/rover-fw/text-embeddings/abc.npz",
    }
    assert os.readlink(layout.on_disk(BIN_LINK)) == str(layout.current / "venv/bin/rover-fw")
    config = load_config(layout.current / "rover.yaml")
    assert config.limits.throttle_cap == 0.1  # the bundle's own keys survive
    assert config.pipeline.weights == str(layout.release("r1") / "models")
    assert config.prompts.cache_dir == str(TEXT_CACHE_DIR)
    assert config.devices.fc == "mavlink:/dev/rover-fc:921600"
    assert config.devices.lidar == "lds2d:LD06:/dev/rover-lidar"
    service = layout.on_disk(Path("/etc/systemd/system") / SERVICE).read_text()
    assert 'Environment="ROVER_TARGET=a brown teddy bear"' in service


def test_update_waits_for_the_doctor_and_rollback_returns(
    tmp_path: Path, layout: Layout, host: Host
) -> None:
    install(fake_bundle(tmp_path, layout, "r1"), layout, host, target=None, doctor=None)
    unit = layout.on_disk(Path("/etc/systemd/system") / SERVICE)
    second = fake_bundle(tmp_path, layout, "r2", ROVER_YAML + "deploy: {watchdog_s: 9}\n")

    failed = install(second, layout, host, target="a red ball", doctor=lambda c: False)
    assert not failed.started and "r1 stays current" in failed.message
    assert layout.current.resolve() == layout.release("r1")
    assert "WatchdogSec=3" in unit.read_text()  # the old release's files are back
    assert layout.release("r2").is_dir()  # unpacked, inactive

    passed = install(second, layout, host, target="a red ball", doctor=lambda c: True)
    assert passed.started
    assert layout.current.resolve() == layout.release("r2")
    assert layout.previous.resolve() == layout.release("r1")
    assert "WatchdogSec=9" in unit.read_text() and "ROVER_TARGET=a red ball" in unit.read_text()

    back = rollback(layout, host)
    assert back.started and layout.current.resolve() == layout.release("r1")
    assert layout.previous.resolve() == layout.release("r2")
    assert "WatchdogSec=3" in unit.read_text()

    install(fake_bundle(tmp_path, layout, "r3"), layout, host, target=None, doctor=None)
    assert sorted(p.name for p in layout.releases.iterdir()) == ["r1", "r3"]  # r2 pruned


def test_a_failed_first_install_is_current_but_not_started(
    tmp_path: Path, layout: Layout, host: Host
) -> None:
    outcome = install(
        fake_bundle(tmp_path, layout, "r1"), layout, host, target=None, doctor=lambda c: False
    )
    assert not outcome.started and "not started" in outcome.message
    assert layout.current.resolve() == layout.release("r1")
    with pytest.raises(InstallError, match="no previous release"):
        rollback(layout, host)


def test_files_only_an_older_release_had_are_removed(
    tmp_path: Path, layout: Layout, host: Host
) -> None:
    install(fake_bundle(tmp_path, layout, "r1"), layout, host, target=None, doctor=None)
    virtual = ROVER_YAML + "devices: {esc: 'dronecan:virtual:bus0'}\n"
    install(fake_bundle(tmp_path, layout, "r2", virtual), layout, host, target=None, doctor=None)
    assert f"etc/systemd/system/{CAN_SERVICE}" not in _files(layout.root)
    assert "etc/modules-load.d/rover-fw.conf" not in _files(layout.root)


def test_uninstall_removes_what_install_created(tmp_path: Path, layout: Layout, host: Host) -> None:
    install(fake_bundle(tmp_path, layout, "r1"), layout, host, target=None, doctor=None)
    install(fake_bundle(tmp_path, layout, "r2"), layout, host, target=None, doctor=None)
    mission = layout.on_disk(STATE_DIR) / "out" / "m1" / "rec.mcap"
    mission.parent.mkdir(parents=True)
    mission.write_bytes(b"mcap")
    uninstall(layout, host, purge=False)
    assert not layout.prefix.exists()
    assert _files(layout.root) == {
        "var/lib/rover-fw/out/m1/rec.mcap",
        "var/lib/rover-fw/text-embeddings/abc.npz",
    }
    uninstall(layout, host, purge=True)
    assert _files(layout.root) == set()


def test_refusals_name_the_problem(tmp_path: Path, layout: Layout, host: Host) -> None:
    bundle = fake_bundle(tmp_path, layout, "r1", "limits: {throttle_cap: 0.1}\n")
    with pytest.raises(InstallError, match="no mission target"):
        install(bundle, layout, host, target=None, doctor=None)
    (layout.release("r1") / "venv" / VENV_DONE).unlink()
    with pytest.raises(InstallError, match=r"run ./install.sh"):
        install(bundle, layout, host, target="x", doctor=None)
    manifest = json.loads((bundle / "bundle.json").read_text())
    other = "aarch64" if manifest["arch"] != "aarch64" else "x86_64"
    (bundle / "bundle.json").write_text(json.dumps({**manifest, "arch": other}))
    with pytest.raises(InstallError, match=f"for {other}"):
        install(bundle, layout, host, target="x", doctor=None)
    (bundle / "bundle.json").write_text("{}")
    with pytest.raises(InstallError, match="not a rover-fw bundle"):
        install(bundle, layout, host, target="x", doctor=None)


def test_the_release_config_is_plain_yaml_with_a_header(
    tmp_path: Path, layout: Layout, host: Host
) -> None:
    install(fake_bundle(tmp_path, layout, "r1"), layout, host, target=None, doctor=None)
    text = (layout.current / "rover.yaml").read_text()
    assert text.startswith("# rover-fw release r1")
    assert yaml.safe_load(text)["devices"]["fc"] == "mavlink:/dev/rover-fc:921600"
