"""Shared fixtures: the shared test data folder, skipped with a reason where absent.

Hypothesis profiles: ``ci`` (the default: hypothesis's own example counts, the fuzz
tests 200 each, see ``support.fuzzing``) and ``fuzz`` (``HYPOTHESIS_PROFILE=fuzz``, what
``make fuzz`` runs on the ``fuzz``-marked tests: 10000 each). Both keep failing inputs
in ``.hypothesis/examples`` (gitignored) and replay them first.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, settings
from hypothesis.database import DirectoryBasedExampleDatabase

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
EXAMPLES = Path(__file__).resolve().parents[1] / ".hypothesis" / "examples"

_database = DirectoryBasedExampleDatabase(EXAMPLES)
settings.register_profile("ci", deadline=None, database=_database)
settings.register_profile(
    "fuzz",
    max_examples=10_000,
    deadline=None,
    database=_database,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    print_blob=True,
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """``faults`` cases (whole missions, minutes in all) run only when ``-m`` names them,
    as ``make faults`` does; a plain run or ``-m "not slow"`` leaves them out."""
    if "faults" in (config.getoption("markexpr") or ""):
        return
    skipped = [item for item in items if item.get_closest_marker("faults") is not None]
    if skipped:
        config.hook.pytest_deselected(items=skipped)
        items[:] = [item for item in items if item.get_closest_marker("faults") is None]


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` beside the checkout; tests using it skip on a user's machine."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared test data not found at {SHARED_DATA} (only present in the workplace)")
    return SHARED_DATA


@pytest.fixture(scope="session")
def shared_maps(shared_data: Path) -> list[Path]:
    """The map_server YAMLs of the shared data: the PERC folder also holds the upstream
    manifest of named points and the upstream world.yaml, whose image is not there."""
    found = []
    for path in sorted((shared_data / "maps").rglob("*.yaml")):
        meta = yaml.safe_load(path.read_text()) or {}
        if "image" in meta and (path.parent / meta["image"]).exists():
            found.append(path)
    return found


@pytest.fixture(scope="session")
def tiny_clip_onnx(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny random-weight CLIP exported to ONNX the way users export theirs.

    No CLIP weights can be downloaded here, so tests build this and load it through
    the same ``pipeline.weights`` path a rover uses.
    """
    pytest.importorskip("open_clip")
    from rover_fw.perception.encoders.export import export_model
    from rover_fw.perception.encoders.random_weights import (
        TINY_MODEL,
        make_random_checkpoint,
        write_model_config,
    )

    root = tmp_path_factory.mktemp("tiny-clip")
    config = write_model_config(root)
    weights = make_random_checkpoint(TINY_MODEL, root / "w.pt", config, seed=5)
    export_model(TINY_MODEL, root / "onnx", weights=str(weights), model_config_file=str(config))
    return root / "onnx"
