"""The wheelhouse checks that need no index: target tags, markers read for the rover, pins."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from rover_fw.deploy.wheelhouse import (
    Target,
    WheelhouseError,
    lock,
    marker_mismatches,
    unpinned,
)


def _wheel(folder: Path, name: str, version: str, requires: list[str]) -> Path:
    path = folder / f"{name}-{version}-py3-none-any.whl"
    meta = f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n" + "".join(
        f"Requires-Dist: {r}\n" for r in requires
    )
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr(f"{name}-{version}.dist-info/METADATA", meta)
    return path


def test_targets_list_every_manylinux_tag_down_to_2014() -> None:
    tags = Target("aarch64", glibc="2.28").platforms()
    assert tags[0] == "manylinux_2_28_aarch64" and tags[-2] == "manylinux_2_17_aarch64"
    assert tags[-1] == "manylinux2014_aarch64" and len(tags) == 13
    options = Target("x86_64").pip_options()
    assert options[:7] == [
        "--only-binary=:all:", "--implementation", "cp", "--python-version", "3.11",
        "--abi", "cp311",
    ]  # fmt: skip
    with pytest.raises(WheelhouseError):
        Target("riscv64")
    with pytest.raises(WheelhouseError):
        Target("aarch64", glibc="2.5")


def test_the_clip_extra_for_aarch64_is_caught_before_any_download(tmp_path: Path) -> None:
    own = _wheel(
        tmp_path,
        "rover_fw",
        "0.1.0",
        [
            "numpy==2.4.6",
            'torch==2.14.1; platform_machine == "x86_64" and extra == "clip"',
            'torch==2.9.1; platform_machine == "aarch64" and extra == "clip"',
        ],
    )
    assert marker_mismatches([own], "rover-fw", [], Target("aarch64")) == []
    found = marker_mismatches([own], "rover-fw", ["clip"], Target("aarch64"))
    assert len(found) == 2
    assert any("torch==2.14.1" in f and "took it" in f and "not needed" in f for f in found)
    assert any("torch==2.9.1" in f and "skipped it" in f and "needed" in f for f in found)


def test_markers_are_followed_through_dependencies_and_their_extras(tmp_path: Path) -> None:
    accel = 'accel==2.0; extra == "fast" and platform_machine == "x86_64"'
    wheels = [
        _wheel(tmp_path, "rover_fw", "0.1.0", ["lib[fast]==1.0"]),
        _wheel(tmp_path, "lib", "1.0", [accel]),
        _wheel(tmp_path, "accel", "2.0", []),
    ]
    assert marker_mismatches(wheels, "rover-fw", [], Target("x86_64")) == []
    (problem,) = marker_mismatches(wheels, "rover-fw", [], Target("aarch64"))
    assert problem.startswith("lib requires accel==2.0")


def test_every_wheel_must_be_pinned(tmp_path: Path) -> None:
    wheels = [
        _wheel(tmp_path, "rover_fw", "0.1.0", []),
        _wheel(tmp_path, "numpy", "2.4.6", []),
        _wheel(tmp_path, "scipy", "1.17.0", []),
        _wheel(tmp_path, "six", "1.17.0", []),
    ]
    constraints = tmp_path / "constraints.txt"
    constraints.write_text(
        "numpy==2.4.6\nscipy==1.17.1  # newer\ntorch==2.14.1; platform_machine == 'x86_64'\n"
    )
    assert unpinned(wheels, constraints, Target("aarch64"), "rover-fw") == [
        "scipy==1.17.0 (constraints: scipy==1.17.1)",
        "six==1.17.0 (constraints: no pin)",
    ]
    assert lock(wheels) == "numpy==2.4.6\nrover-fw==0.1.0\nscipy==1.17.0\nsix==1.17.0\n"
