"""Whole-firmware tests against the simulated rover; they need PyBullet rendering."""

from __future__ import annotations

from pathlib import Path

import pytest

BUNDLED_MAP = (
    Path(__file__).resolve().parents[2] / "rover_fw/assets/maps/aws_small_warehouse/map.yaml"
)


@pytest.fixture(scope="session")
def bundled_map() -> Path:
    pytest.importorskip("pybullet")
    return BUNDLED_MAP


@pytest.fixture(scope="session")
def egl() -> None:
    """Missions need the EGL renderer; TinyRenderer takes seconds per frame on this map."""
    pytest.importorskip("pybullet")
    from sim_hal.world.engine import Engine, RenderBackendError

    try:
        engine = Engine("egl")
    except RenderBackendError as exc:
        pytest.skip(f"PyBullet EGL rendering unavailable: {exc}")
    engine.close()
