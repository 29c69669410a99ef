"""``make bundle`` for real: a bundle for this machine installed with no network into a
fresh prefix (then updated, rolled back, removed), and an aarch64 bundle whose wheels
all resolve. Built without the clip extra (the rover needs no torch), so each build
downloads about 60 wheels, from pip's cache once it is warm.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tarfile
import time
from pathlib import Path

import pytest
from support.systemd import verify_units

pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]


def _build(arch: str, out: Path, *args: str) -> tuple[Path, float]:
    t0 = time.monotonic()
    cmd = [sys.executable, "-m", "rover_fw", "bundle", "--arch", arch, "--out", str(out), *args]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    seconds = time.monotonic() - t0
    (tar,) = out.glob("*.tar")
    return tar, seconds


@pytest.fixture(scope="module")
def native_bundle(
    package_index: None, tiny_clip_onnx: Path, tmp_path_factory: pytest.TempPathFactory
) -> Path:
    """This machine's bundle with a tiny ONNX export and its prompt cache, unpacked."""
    from rover_fw.config import load_config
    from rover_fw.perception.encoders.random_weights import TINY_MODEL
    from rover_fw.runtime.launch import build_clip

    work = tmp_path_factory.mktemp("native")
    config = work / "rover.yaml"
    config.write_text(
        f"pipeline: {{encoder: onnx, precision: fp32, model: {TINY_MODEL},"
        f" weights: '{tiny_clip_onnx}', device: cpu}}\n"
        f"prompts: {{cache_dir: '{work / 'cache'}', target_text: a brown teddy bear}}\n"
    )
    build_clip(load_config(config), "a brown teddy bear")
    tar, seconds = _build(os.uname().machine, work / "dist", "--config", str(config))
    print(f"\n{os.uname().machine} bundle: {tar.stat().st_size / 1e6:.0f} MB in {seconds:.0f} s")
    with tarfile.open(tar) as archive:
        archive.extractall(work / "unpacked", filter="data")
    (folder,) = (work / "unpacked").iterdir()
    return folder


def _run(*argv: str | Path, offline: bool = False) -> subprocess.CompletedProcess[str]:
    """Run, with no network at all when ``offline`` and a network namespace can be made."""
    cmd = [str(a) for a in argv]
    if offline and shutil.which("unshare"):
        probe = subprocess.run(["unshare", "-n", "true"], capture_output=True, check=False)
        if probe.returncode == 0:
            cmd = ["unshare", "-n", *cmd]
    env = {**os.environ, "PYTHON": sys.executable}
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600, check=False)


def _rerelease(bundle: Path, dest: Path, release: str) -> Path:
    """The same bundle as another release (what the next `make bundle` would be)."""
    shutil.copytree(bundle, dest, symlinks=True)
    manifest = json.loads((dest / "bundle.json").read_text())
    (dest / "bundle.json").write_text(json.dumps({**manifest, "release": release}, indent=2))
    sums = subprocess.run(
        ["sha256sum", "bundle.json"], cwd=dest, capture_output=True, text=True, check=True
    ).stdout
    lines = [ln for ln in (dest / "SHA256SUMS").read_text().splitlines() if "bundle.json" not in ln]
    (dest / "SHA256SUMS").write_text("\n".join([*lines, sums.strip()]) + "\n")
    return dest


def test_offline_install_update_rollback_uninstall(native_bundle: Path, tmp_path: Path) -> None:
    prefix, root = tmp_path / "opt" / "rover-fw", tmp_path / "root"
    release = json.loads((native_bundle / "bundle.json").read_text())["release"]
    layout = ["--prefix", prefix, "--root", root]

    t0 = time.monotonic()
    first = _run(native_bundle / "install.sh", *layout, offline=True)
    print(f"\noffline install: {time.monotonic() - t0:.0f} s")
    # no CAN bus, FC, camera or LiDAR on this machine: installed, not started
    assert first.returncode == 3, first.stdout[-3000:] + first.stderr[-3000:]
    assert "the rover cannot drive" in first.stdout and "not started" in first.stdout
    assert (prefix / "current").resolve() == prefix / "releases" / release
    rover_fw = prefix / "current" / "venv" / "bin" / "rover-fw"
    assert _run(rover_fw, "--version").stdout.strip() == "rover-fw 0.1.0"
    imports = _run(prefix / "current/venv/bin/python", "-c", "import onnxruntime, cv2, can")
    assert imports.returncode == 0, imports.stderr
    units = sorted((root / "etc/systemd/system").glob("*.service"))
    assert [u.name for u in units] == ["rover-fw-can.service", "rover-fw.service"]
    assert verify_units(units) == ""
    models = prefix / "current" / "models"
    assert sorted(p.name for p in models.iterdir()) == [
        "rover-clip.json", "text.onnx", "tokenizer.json", "visual.onnx",
    ]  # fmt: skip
    assert list((root / "var/lib/rover-fw/text-embeddings").glob("*.npz"))

    # the next release; its venv would be the same offline pip install again (~45 s), so
    # it shares the first one's, and the update runs `rover-fw install` as install.sh would
    second = _rerelease(native_bundle, tmp_path / "second", "0.1.0-next")
    (prefix / "releases" / "0.1.0-next").mkdir()
    (prefix / "releases" / "0.1.0-next" / "venv").symlink_to(prefix / "releases" / release / "venv")
    update = _run(rover_fw, "install", "--bundle", second, *layout, "--skip-doctor", offline=True)
    assert update.returncode == 0, update.stdout[-3000:] + update.stderr[-3000:]
    assert (prefix / "current").resolve().name == "0.1.0-next"
    assert (prefix / "previous").resolve().name == release

    back = _run(rover_fw, "install", "--rollback", *layout)
    assert back.returncode == 0, back.stderr
    assert (prefix / "current").resolve().name == release
    assert (prefix / "previous").resolve().name == "0.1.0-next"

    gone = _run(root / "usr/local/bin/rover-fw", "uninstall", *layout, "--purge")
    assert gone.returncode == 0, gone.stderr
    assert not prefix.exists()
    assert [p for p in root.rglob("*") if not p.is_dir()] == []


def test_damaged_bundles_are_refused(native_bundle: Path, tmp_path: Path) -> None:
    broken = shutil.copytree(native_bundle, tmp_path / "broken", symlinks=True)
    (broken / "config" / "rover.yaml").write_text("limits: {throttle_cap: 0.9}\n")
    done = _run(broken / "install.sh", "--prefix", tmp_path / "opt", "--root", tmp_path / "r")
    assert done.returncode == 2 and "damaged" in done.stderr
    assert not (tmp_path / "opt").exists()


def test_aarch64_bundle_resolves_every_wheel(package_index: None, tmp_path: Path) -> None:
    tar, seconds = _build("aarch64", tmp_path)
    print(f"\naarch64 bundle: {tar.stat().st_size / 1e6:.0f} MB in {seconds:.0f} s")
    with tarfile.open(tar) as archive:
        names = archive.getnames()
        lock = archive.extractfile(next(n for n in names if n.endswith("requirements.lock")))
        pins = lock.read().decode().split()
    wheels = [Path(n).name for n in names if n.endswith(".whl")]
    assert len(wheels) == len(pins) > 40
    foreign = [w for w in wheels if not (w.endswith("-none-any.whl") or "aarch64" in w)]
    assert foreign == []
    assert "onnxruntime==1.32.0" in pins and "numpy==2.4.6" in pins
    assert not any(p.startswith(("torch==", "nvidia-", "pybullet==")) for p in pins)
