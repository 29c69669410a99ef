"""Install, update, roll back and remove a release from an unpacked bundle.

``install.sh`` (in the bundle) makes the release's venv offline from the wheelhouse and
then runs ``rover-fw install`` from it, which lands here: the release gets its config
(the bundle's, pointed at the installed models, the state directory and the stable
serial names), its models and its system files; those are activated; the doctor runs
on the new config; only if it passes does ``current`` move to the new release (the old
one becomes ``previous``) and the service restart on it. A failing doctor puts the old
release's system files back and restarts the old service. ``--rollback`` swaps
``current`` and ``previous``. Off the rover (root not ``/``, not root, no systemd) the
files are written all the same and the systemctl/udevadm steps are only printed.
"""

from __future__ import annotations

import json
import os
import pwd
import shutil
import subprocess
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from rover_fw.config import ConfigError, RoverConfig, load_config
from rover_fw.config.schema import Deploy
from rover_fw.deploy.layout import (
    CAN_SERVICE,
    SERVICE,
    STABLE_PORTS,
    STATE_DIR,
    TEXT_CACHE_DIR,
    Layout,
    serial_port,
    with_port,
)
from rover_fw.deploy.system_files import SYSUSERS, render

BIN_LINK = Path("/usr/local/bin/rover-fw")
BUNDLE_MANIFEST = "bundle.json"
VENV_DONE = ".rover-fw-complete"  # written by install.sh once pip finished

Doctor = Callable[[RoverConfig], bool]


class InstallError(RuntimeError):
    """The bundle or the prefix is not in a state this step can work with; says why."""


@dataclass(frozen=True)
class BundleInfo:
    release: str
    version: str
    arch: str
    python: str
    models: tuple[str, ...]

    @classmethod
    def read(cls, bundle: Path) -> BundleInfo:
        path = bundle / BUNDLE_MANIFEST
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            return cls(
                str(data["release"]),
                str(data["version"]),
                str(data["arch"]),
                str(data["python"]),
                tuple(data["models"]),
            )
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise InstallError(f"{path}: not a rover-fw bundle manifest ({exc})") from None


@dataclass(frozen=True)
class Outcome:
    release: Path
    started: bool
    message: str


class Host:
    """Runs the systemctl/udevadm steps on the rover, or prints them everywhere else."""

    def __init__(self, live: bool, echo: Callable[[str], None] = print) -> None:
        self.live = live
        self.echo = echo

    def run(self, *argv: str) -> bool:
        if not self.live:
            self.echo(f"(not the live system) would run: {' '.join(argv)}")
            return True
        try:  # a Type=notify start waits for READY, up to the unit's TimeoutStartSec
            done = subprocess.run(argv, check=False, capture_output=True, text=True, timeout=300)
        except subprocess.TimeoutExpired:
            self.echo(f"warning: {' '.join(argv)} did not finish in 300 s")
            return False
        if done.returncode != 0:
            self.echo(f"warning: {' '.join(argv)} failed: {done.stderr.strip()}")
        return done.returncode == 0


def _resolved(link: Path) -> Path | None:
    return link.resolve() if link.is_symlink() and link.resolve().is_dir() else None


def _point(link: Path, release: Path) -> None:
    """Atomically make ``link`` point at ``release`` (relative, so the prefix can move)."""
    tmp = link.with_name(f".{link.name}.tmp")
    tmp.unlink(missing_ok=True)
    tmp.symlink_to(os.path.relpath(release, link.parent))
    os.replace(tmp, link)


def _deployed_config(bundle: Path, release: Path, info: BundleInfo) -> RoverConfig:
    """The bundle's config with what only the install knows, written to ``release``."""
    source = bundle / "config" / "rover.yaml"
    try:
        config = load_config(source)
    except ConfigError as exc:
        raise InstallError(str(exc)) from None
    data: dict[str, Any] = yaml.safe_load(source.read_text(encoding="utf-8")) or {}
    overlay: dict[str, dict[str, str]] = {"prompts": {"cache_dir": str(TEXT_CACHE_DIR)}}
    if info.models:
        overlay["pipeline"] = {"weights": str(release / "models")}
    stable = {"fc": config.deploy.fc_usb, "lidar": config.deploy.lidar_usb}
    for kind, usb_ids in stable.items():
        text = getattr(config.devices, kind)
        if usb_ids and serial_port(kind, text):
            overlay.setdefault("devices", {})[kind] = with_port(kind, text, STABLE_PORTS[kind])
    for section, values in overlay.items():
        data[section] = {**(data.get(section) or {}), **values}
    header = (
        f"# rover-fw release {info.release}: the bundle's config/rover.yaml with the keys\n"
        f"# rover-fw install sets ({', '.join(sorted(overlay))}); see docs/deploying.md.\n"
    )
    target = release / "rover.yaml"
    target.write_text(header + yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return load_config(target)


def stage(bundle: Path, layout: Layout, target: str | None) -> tuple[Path, RoverConfig]:
    """Fill the release of ``bundle`` (whose venv install.sh made): config, models, files."""
    info = BundleInfo.read(bundle)
    machine = os.uname().machine
    if info.arch != machine:
        raise InstallError(f"this bundle is for {info.arch}; this machine is {machine}")
    release = layout.release(info.release)
    if not (release / "venv" / VENV_DONE).is_file():
        raise InstallError(
            f"{release / 'venv'}: no finished venv for release {info.release}; run "
            "./install.sh from the unpacked bundle (it builds the venv offline, then runs this)"
        )
    shutil.copy2(bundle / BUNDLE_MANIFEST, release / BUNDLE_MANIFEST)
    models = release / "models"
    if models.exists():
        shutil.rmtree(models)
    if info.models:
        models.mkdir()
        for name in info.models:
            shutil.copy2(bundle / "models" / name, models / name)
    config = _deployed_config(bundle, release, info)
    mission = target or config.prompts.target_text
    if not mission:
        raise InstallError(
            "no mission target: set prompts.target_text in the rover config or pass --target"
        )
    system = release / "system"
    if system.exists():
        shutil.rmtree(system)
    for path, text in render(config, layout, mission).items():
        out = system / path.relative_to("/")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    return release, config


def _record(layout: Layout) -> dict[str, Any]:
    try:
        return json.loads(layout.record.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {"files": [], "user_created": False}


def activate(layout: Layout, release: Path, host: Host, user: str) -> None:
    """Put ``release``'s system files under root (dropping files only an older one had)
    and, on the rover, create the user and reload systemd and udev."""
    system = release / "system"
    new = sorted(Path("/", p.relative_to(system)) for p in system.rglob("*") if p.is_file())
    record = _record(layout)
    for old in set(map(Path, record["files"])) - {*new, BIN_LINK}:
        layout.on_disk(old).unlink(missing_ok=True)
    for path in new:
        dest = layout.on_disk(path)
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(system / path.relative_to("/"), dest)
    link = layout.on_disk(BIN_LINK)
    link.parent.mkdir(parents=True, exist_ok=True)
    link.unlink(missing_ok=True)
    link.symlink_to(layout.current / "venv" / "bin" / "rover-fw")
    existed = _user_exists(user)
    host.run("systemd-sysusers", str(SYSUSERS))
    record = {
        "files": [str(p) for p in [*new, BIN_LINK]],
        "user": user,
        "user_created": record.get("user_created", False) or (host.live and not existed),
    }
    layout.prefix.mkdir(parents=True, exist_ok=True)
    layout.record.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    host.run("systemctl", "daemon-reload")
    host.run("udevadm", "control", "--reload")
    host.run("udevadm", "trigger", "--subsystem-match=tty", "--action=add")
    if (system / "etc" / "systemd" / "system" / CAN_SERVICE).is_file():
        host.run("modprobe", "-a", "can", "can_raw")
        host.run("systemctl", "enable", CAN_SERVICE)
        host.run("systemctl", "restart", CAN_SERVICE)


def _user_exists(user: str) -> bool:
    try:
        pwd.getpwnam(user)
    except KeyError:
        return False
    return True


def _seed_text_cache(bundle: Path, layout: Layout, host: Host, user: str) -> None:
    """The bundle's prompt embeddings into the service's writable cache (owned by it)."""
    cache = layout.on_disk(TEXT_CACHE_DIR)
    files = sorted((bundle / "prompt-cache").glob("*.npz"))
    if not files:
        return
    cache.mkdir(parents=True, exist_ok=True)
    for src in files:
        shutil.copy2(src, cache / src.name)
    if host.live and _user_exists(user):
        entry = pwd.getpwnam(user)
        for path in (layout.on_disk(STATE_DIR), cache, *cache.iterdir()):
            os.chown(path, entry.pw_uid, entry.pw_gid)


def _switch(layout: Layout, release: Path) -> None:
    """``current`` -> ``release``, ``previous`` -> the old current; older releases go."""
    old = _resolved(layout.current)
    if old is not None and old != release.resolve():
        _point(layout.previous, old)
    _point(layout.current, release)
    keep = {p for p in (_resolved(layout.current), _resolved(layout.previous)) if p is not None}
    for other in layout.releases.iterdir():
        if other.resolve() not in keep:
            shutil.rmtree(other)


def _restart(host: Host) -> bool:
    return host.run("systemctl", "enable", SERVICE) and host.run("systemctl", "restart", SERVICE)


def install(
    bundle: Path, layout: Layout, host: Host, *, target: str | None, doctor: Doctor | None
) -> Outcome:
    """Install ``bundle`` as the next release; the service moves to it only if ``doctor``
    passes (``None``: skipped). The doctor runs with the service stopped, since the
    firmware holds the serial ports and the camera."""
    release, config = stage(bundle, layout, target)
    user = config.deploy.user
    old = _resolved(layout.current)
    if old is not None:
        host.run("systemctl", "stop", SERVICE)
    activate(layout, release, host, user)
    _seed_text_cache(bundle, layout, host, user)
    if doctor is not None and not doctor(config):
        if old is not None and old != release.resolve():
            activate(layout, old, host, user)
            _restart(host)
            return Outcome(
                release,
                False,
                f"doctor failed: {old.name} stays current and was restarted; {release.name} "
                "is unpacked but inactive (fix what the doctor says, then install again)",
            )
        _switch(layout, release)
        return Outcome(
            release,
            False,
            f"doctor failed: {release.name} is installed but the service was not started "
            "(fix what the doctor says, then: rover-fw doctor && "
            f"systemctl enable --now {SERVICE})",
        )
    _switch(layout, release)
    started = _restart(host)
    return Outcome(release, started, f"{release.name} is current; {SERVICE} (re)started")


def rollback(layout: Layout, host: Host) -> Outcome:
    """Back to the previous release with its own system files (no doctor: it ran before)."""
    previous, current = _resolved(layout.previous), _resolved(layout.current)
    if previous is None or current is None:
        raise InstallError(f"{layout.previous}: no previous release to roll back to")
    host.run("systemctl", "stop", SERVICE)
    # the user from the record: this code's schema may not read the older release's config
    activate(layout, previous, host, _record(layout).get("user", Deploy().user))
    _point(layout.current, previous)
    _point(layout.previous, current)
    started = _restart(host)
    return Outcome(previous, started, f"rolled back to {previous.name} (previous: {current.name})")


def uninstall(layout: Layout, host: Host, *, purge: bool) -> list[Path]:
    """Remove what install created: units, rules, link, the prefix; ``purge`` also the
    state (recordings, caches) and the service user if install created it."""
    record = _record(layout)
    host.run("systemctl", "disable", "--now", SERVICE, CAN_SERVICE)
    removed = []
    for path in map(Path, record["files"]):
        disk = layout.on_disk(path)
        if disk.is_symlink() or disk.exists():
            disk.unlink()
            removed.append(disk)
    host.run("systemctl", "daemon-reload")
    host.run("udevadm", "control", "--reload")
    for entry in (layout.current, layout.previous, layout.record):
        entry.unlink(missing_ok=True)
    if layout.releases.exists():
        shutil.rmtree(layout.releases)
        removed.append(layout.releases)
    if layout.prefix.exists() and not any(layout.prefix.iterdir()):
        layout.prefix.rmdir()
    if purge:
        state = layout.on_disk(STATE_DIR)
        if state.exists():
            shutil.rmtree(state)
            removed.append(state)
        if record.get("user_created"):
            host.run("userdel", str(record["user"]))
    return removed
