"""``systemd-analyze verify`` on generated unit files, wherever they were written."""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Iterable
from pathlib import Path

import pytest


def verify_units(units: Iterable[Path]) -> str:
    """What ``systemd-analyze verify`` says about ``units`` ('' when it accepts them).

    Skips without the tool (Debian's systemd package; ``make test`` installs it as root).
    """
    tool = shutil.which("systemd-analyze")
    if tool is None:
        pytest.skip("systemd-analyze not found: apt-get install systemd (make test does, as root)")
    done = subprocess.run(
        [tool, "verify", "--man=no", *map(str, units)],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    status = f"exit {done.returncode}\n" if done.returncode else ""
    return status + done.stdout + done.stderr
