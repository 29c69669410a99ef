"""Whole-firmware tests against the simulated rover; they need PyBullet rendering."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from rover_fw.cli.bench_table import BUNDLED_MAP


@pytest.fixture(scope="session")
def bundled_map() -> Path:
    pytest.importorskip("pybullet")
    return BUNDLED_MAP


@pytest.fixture(scope="session")
def egl() -> None:
    """Missions need the EGL renderer; TinyRenderer takes seconds per frame on this map.

    open_clip (torch, triton) is loaded first where installed, as ``launch.try_clip``
    does for the product: once EGL has loaded Mesa's LLVM into this process, a later
    ``import open_clip`` segfaults (triton's own LLVM), and the doctor's tests import it.
    """
    pytest.importorskip("pybullet")
    if importlib.util.find_spec("open_clip") is not None:
        importlib.import_module("open_clip")
    from sim_hal.world.engine import Engine, RenderBackendError

    try:
        engine = Engine("egl")
    except RenderBackendError as exc:
        pytest.skip(f"PyBullet EGL rendering unavailable: {exc}")
    engine.close()
