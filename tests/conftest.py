"""Shared fixtures: the shared test data folder, skipped with a reason where absent."""

from __future__ import annotations

from pathlib import Path

import pytest

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` beside the checkout; tests using it skip on a user's machine."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared test data not found at {SHARED_DATA} (only present in the workplace)")
    return SHARED_DATA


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
