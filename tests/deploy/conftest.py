"""The bundle suites need pip to reach the package index (PyPI): skip with why otherwise."""

from __future__ import annotations

import subprocess
import sys

import pytest

from rover_fw.deploy.wheelhouse import Target


@pytest.fixture(scope="session")
def package_index(tmp_path_factory: pytest.TempPathFactory) -> None:
    """One small aarch64 wheel of the pinned set, which only the index can serve."""
    done = subprocess.run(
        [
            sys.executable, "-m", "pip", "download", "--no-deps", "--timeout", "15",
            "--retries", "1", *Target("aarch64").pip_options(),
            "-d", str(tmp_path_factory.mktemp("probe")), "msgpack==1.1.2",
        ],
        capture_output=True,
        text=True,
        check=False,
        timeout=180,
    )  # fmt: skip
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        pytest.skip(f"the package index is unreachable from here (pip: {last})")
