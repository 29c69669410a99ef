"""``pipeline.mode: auto`` overlaps the stages only where a core is left for them."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from rover_fw.config.schema import Pipeline
from rover_fw.runtime.pipeline_mode import choose_mode, usable_cores


def source(runs_on: str | None) -> SimpleNamespace:
    """A perception source; None: one without an encoder (the oracle)."""
    return SimpleNamespace(encoder=None if runs_on is None else SimpleNamespace(runs_on=runs_on))


@pytest.mark.parametrize(
    ("runs_on", "threads", "cores", "mode"),
    [
        ("CPU", None, 2, "sequential"),  # every core for the encoder: overlap only steals
        ("CPU", 2, 2, "sequential"),
        ("CPU", 1, 2, "concurrent"),  # a core left for the other stages
        ("CUDAExecutionProvider", None, 2, "concurrent"),
        ("cuda:0", None, 1, "concurrent"),
        (None, None, 2, "concurrent"),  # the oracle: no encoder
    ],
)
def test_auto_picks_by_where_the_encoder_runs(
    runs_on: str | None, threads: int | None, cores: int, mode: str
) -> None:
    chosen, why = choose_mode(Pipeline(encoder_threads=threads), source(runs_on), cores=cores)
    assert chosen == mode and why.startswith("auto: ")


def test_a_configured_mode_is_kept() -> None:
    for mode in ("concurrent", "sequential"):
        assert choose_mode(Pipeline(mode=mode), source("CPU"), cores=2) == (mode, "configured")
    assert usable_cores() >= 1
