"""Shared fixtures: the shared test data folder, skipped with a reason where absent."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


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
