"""The wheelhouse of a bundle: the pinned set as wheels for the rover's platform.

``pip download --platform ... --only-binary=:all:`` fetches wheels for another machine,
but pip still evaluates environment markers for the machine it runs on: a requirement
marked ``platform_machine == 'aarch64'`` is skipped on an x86_64 laptop, and one marked
``'x86_64'`` is taken (the clip extra's torch pair is exactly that). So every marker of
the resolved set is evaluated again for the target, and the build fails when that
would change what gets installed, instead of shipping a wheelhouse the rover cannot use.
Every wheel must also be pinned by ``constraints.txt``.
"""

from __future__ import annotations

import subprocess
import sys
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass
from email.parser import Parser
from pathlib import Path

from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import NormalizedName, canonicalize_name, parse_wheel_filename

ARCHES = ("x86_64", "aarch64")
#: pyproject's requires-python is >=3.11,<3.12
PYTHON = "3.11"
#: glibc of Ubuntu 22.04 (JetPack 6); Debian 12 and Ubuntu 24.04 have newer ones
DEFAULT_GLIBC = "2.35"
#: manylinux2014 = manylinux_2_17, the oldest tag current wheels carry
OLDEST_GLIBC_MINOR = 17


class WheelhouseError(RuntimeError):
    """The pinned set does not resolve to wheels the target can install; says which."""


@dataclass(frozen=True)
class Target:
    """The rover's platform: CPU architecture, Python and the glibc its OS ships."""

    arch: str
    python: str = PYTHON
    glibc: str = DEFAULT_GLIBC

    def __post_init__(self) -> None:
        if self.arch not in ARCHES:
            raise WheelhouseError(f"architecture {self.arch!r} is not one of {', '.join(ARCHES)}")
        major, _, minor = self.glibc.partition(".")
        if major != "2" or not minor.isdigit() or int(minor) < OLDEST_GLIBC_MINOR:
            raise WheelhouseError(f"glibc {self.glibc!r}: expected 2.N with N >= 17")

    def platforms(self) -> list[str]:
        """Every manylinux tag a wheel may carry to run on this glibc (pip 23 does not
        expand ``manylinux_2_35`` down to older tags by itself)."""
        newest = int(self.glibc.split(".")[1])
        tags = [f"manylinux_2_{n}_{self.arch}" for n in range(newest, OLDEST_GLIBC_MINOR - 1, -1)]
        return [*tags, f"manylinux2014_{self.arch}"]

    def pip_options(self) -> list[str]:
        platforms = [arg for tag in self.platforms() for arg in ("--platform", tag)]
        return [
            "--only-binary=:all:",
            "--implementation",
            "cp",
            "--python-version",
            self.python,
            "--abi",
            "cp" + self.python.replace(".", ""),
            *platforms,
        ]

    def environment(self) -> dict[str, str]:
        """Marker variables as they read on the rover (the rest as on this machine)."""
        env = default_environment()
        if env["python_version"] != self.python:
            env["python_full_version"] = f"{self.python}.0"
        env.update(platform_machine=self.arch, python_version=self.python)
        return env


def requirements(wheel: Path) -> list[Requirement]:
    """``Requires-Dist`` of a wheel, from its METADATA."""
    with zipfile.ZipFile(wheel) as zf:
        name = next(n for n in zf.namelist() if n.endswith(".dist-info/METADATA"))
        meta = Parser().parsestr(zf.read(name).decode("utf-8"))
    return [Requirement(line) for line in meta.get_all("Requires-Dist") or []]


def marker_mismatches(
    wheels: Iterable[Path], root: str, extras: Iterable[str], target: Target
) -> list[str]:
    """Requirements reachable from ``root[extras]`` whose markers read one way on this
    machine and the other on ``target``: pip took (or skipped) them for the wrong one."""
    requires = {parse_wheel_filename(w.name)[0]: requirements(w) for w in wheels}
    env = target.environment()
    host = default_environment()["platform_machine"]
    wanted: dict[NormalizedName, set[str]] = {canonicalize_name(root): set(extras)}
    todo = [canonicalize_name(root)]
    done: set[tuple[NormalizedName, frozenset[str]]] = set()
    problems: list[str] = []
    while todo:
        name = todo.pop()
        key = (name, frozenset(wanted[name]))
        if key in done:
            continue
        done.add(key)
        for req in requires.get(name, []):
            for extra in {"", *wanted[name]}:
                here = req.marker is None or req.marker.evaluate({"extra": extra})
                there = req.marker is None or req.marker.evaluate({**env, "extra": extra})
                if here != there:
                    problems.append(
                        f"{name} requires {req}: pip on this {host} machine "
                        f"{'took' if here else 'skipped'} it, on {target.arch} it is "
                        f"{'needed' if there else 'not needed'}"
                    )
                if there:
                    child = canonicalize_name(req.name)
                    wanted.setdefault(child, set()).update(req.extras)
                    todo.append(child)
    return sorted(set(problems))


def pins(constraints: Path, target: Target) -> dict[NormalizedName, Requirement]:
    """The constraints that apply on ``target``, by project name."""
    env = target.environment()
    found: dict[NormalizedName, Requirement] = {}
    for line in constraints.read_text(encoding="utf-8").splitlines():
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        req = Requirement(text)
        if req.marker is None or req.marker.evaluate(env):
            found[canonicalize_name(req.name)] = req
    return found


def unpinned(wheels: Iterable[Path], constraints: Path, target: Target, own: str) -> list[str]:
    """Wheels whose version ``constraints`` does not pin (``own`` is exempt: it is built)."""
    pinned = pins(constraints, target)
    problems = []
    for wheel in wheels:
        name, version, *_ = parse_wheel_filename(wheel.name)
        if name == canonicalize_name(own):
            continue
        pin = pinned.get(name)
        if pin is None or version not in pin.specifier:
            problems.append(f"{name}=={version} (constraints: {pin or 'no pin'})")
    return sorted(problems)


def _pip(args: list[str], log: Path) -> None:
    with log.open("a", encoding="utf-8") as out:
        done = subprocess.run(
            [sys.executable, "-m", "pip", *args], stdout=out, stderr=subprocess.STDOUT, check=False
        )
    if done.returncode != 0:
        tail = "\n".join(log.read_text(encoding="utf-8").splitlines()[-15:])
        raise WheelhouseError(f"pip {args[0]} failed (log {log}):\n{tail}")


def build_wheel(project: Path, out: Path, log: Path) -> Path:
    """The project's own wheel, built as pip builds it (isolated, from pyproject's backend)."""
    _pip(["wheel", "--no-deps", "--quiet", "-w", str(out), str(project)], log)
    return next(out.glob("*.whl"))


def download(
    wheel: Path,
    extras: Iterable[str],
    target: Target,
    *,
    constraints: Path,
    dest: Path,
    log: Path,
) -> list[Path]:
    """``wheel[extras]`` and its pinned dependencies as wheels for ``target`` in ``dest``,
    checked against the target's markers and the pins; returns the wheels."""
    extras = sorted(extras)
    root = parse_wheel_filename(wheel.name)[0]
    early = marker_mismatches([wheel], root, extras, target)
    if early:
        raise WheelhouseError(_mismatch_message(early, target))
    spec = f"{wheel}[{','.join(extras)}]" if extras else str(wheel)
    _pip(
        [
            "download",
            "--progress-bar",
            "off",
            *target.pip_options(),
            "-c",
            str(constraints),
            "-d",
            str(dest),
            spec,
        ],
        log,
    )
    wheels = sorted(dest.glob("*.whl"))
    problems = marker_mismatches(wheels, root, extras, target)
    if problems:
        raise WheelhouseError(_mismatch_message(problems, target))
    loose = unpinned(wheels, constraints, target, root)
    if loose:
        raise WheelhouseError(
            "not pinned by constraints.txt (the bundle ships the pinned set only): "
            + "; ".join(loose)
        )
    return wheels


def _mismatch_message(problems: list[str], target: Target) -> str:
    return (
        f"pip resolves markers for this machine, not for {target.arch}, and here that changes "
        "the set:\n  " + "\n  ".join(problems) + "\nbuild without the extra that needs them "
        f"(the rover runs the ONNX export without torch) or on an {target.arch} machine"
    )


def lock(wheels: Iterable[Path]) -> str:
    """``name==version`` of every wheel: what install.sh installs, nothing resolved anew."""
    rows = sorted(f"{n}=={v}" for n, v, *_ in (parse_wheel_filename(w.name) for w in wheels))
    return "\n".join(rows) + "\n"
