"""PerceptionFrontend from the rover config: Frame -> Perception, stage by stage."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hal.perception import Perception
from hal.types import ColorOrder, Frame
from rover_fw.config import load_config_text
from rover_fw.middleware.prompts import target_database
from rover_fw.perception.encoders.ort_backend import OrtEncoder
from rover_fw.runtime.clip_source import NO_TARGET, PerceptionFrontend

pytest.importorskip("open_clip")

from rover_fw.perception.encoders.random_weights import (
    TINY_MODEL,
)


def rover_config(
    tiny_clip_onnx: Path, cache: Path, pipeline: str = "", prompts: str = "", extra: str = ""
):
    return load_config_text(
        f"pipeline: {{encoder: onnx, model: {TINY_MODEL}, weights: '{tiny_clip_onnx}', device: cpu"
        f"{pipeline}}}\nprompts: {{cache_dir: '{cache}'{prompts}}}\n{extra}"
    )


def camera(seed: int = 0, h: int = 480, w: int = 640) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = np.linspace(0, 255, w, dtype=np.float32)[None, :, None]
    return np.clip(base + rng.normal(0, 30, (h, w, 3)), 0, 255).astype(np.uint8)


def test_frame_to_perception_in_three_stages(tiny_clip_onnx: Path, tmp_path: Path) -> None:
    front = PerceptionFrontend.from_config(
        rover_config(tiny_clip_onnx, tmp_path), "a brown teddy bear"
    )
    frame = Frame(camera(), stamp=12.5, seq=3)
    tiles = front.preprocess(frame)
    assert tiles.batch.shape == (6, 3, 64, 64)  # the model's own input size
    embedded = front.infer(tiles)
    assert embedded.embeddings.shape == (6, 64)
    perception = front.correlate(embedded)
    assert isinstance(perception, Perception) and perception.source == "clip"
    assert (perception.rows, perception.cols) == (2, 3)
    assert perception.stamp == 12.5 and perception.seq == 3
    for grid in (perception.navigability, perception.target):
        assert grid.dtype == np.float32 and np.all(np.abs(grid) <= 1)
    assert np.all(perception.familiarity == 0.0)  # nothing seen yet
    np.testing.assert_allclose(perception.std.ravel(), tiles.std)
    soon = front(Frame(frame.image, stamp=13.0, seq=4))  # merged, but not settled yet
    assert np.all(soon.familiarity == 0.0)
    later = Frame(frame.image, stamp=12.5 + 2 * front.familiarity.settings.settle_s, seq=5)
    again = front(later)  # all stages at once, the same view seen before: now familiar
    np.testing.assert_allclose(again.navigability, perception.navigability, atol=1e-6)
    decay = 2 ** (-(later.stamp - 13.0) / front.familiarity.settings.half_life_s)  # last seen
    np.testing.assert_allclose(again.familiarity, decay, atol=1e-5)
    front.reset_mission()
    assert np.all(front(frame).familiarity == 0.0)


def test_warm_start_encodes_no_text(tiny_clip_onnx: Path, tmp_path: Path, monkeypatch) -> None:
    calls: list[int] = []
    real = OrtEncoder.encode_texts

    def counting(self, texts):
        calls.append(len(texts))
        return real(self, texts)

    monkeypatch.setattr(OrtEncoder, "encode_texts", counting)
    config = rover_config(tiny_clip_onnx, tmp_path / "cache")
    cold = PerceptionFrontend.from_config(config, "a red ball")
    n_prompts = len(cold.navigability.database.prompts) + len(cold.target.database.prompts)
    assert sum(calls) == n_prompts
    calls.clear()
    warm = PerceptionFrontend.from_config(config, "a red ball")
    assert calls == []
    frame = Frame(camera(1), 0.0)
    np.testing.assert_allclose(warm(frame).target, cold(frame).target, atol=1e-6)
    warm.set_target(target_database("a green cup"))  # a new target encodes only its prompts
    assert 0 < sum(calls) <= len(warm.target.database.prompts)


def test_no_target_means_no_tile_claims_one(tiny_clip_onnx: Path, tmp_path: Path) -> None:
    front = PerceptionFrontend.from_config(rover_config(tiny_clip_onnx, tmp_path))
    assert front.target is None
    np.testing.assert_array_equal(front(Frame(camera(), 0.0)).target, NO_TARGET)


def test_config_drives_grid_colour_order_and_familiarity(
    tiny_clip_onnx: Path, tmp_path: Path
) -> None:
    config = rover_config(
        tiny_clip_onnx,
        tmp_path,
        pipeline=", grid_rows: 3, grid_cols: 4",
        extra="familiarity: {capacity: 10, merge: rolling, half_life_s: null}\n",
    )
    front = PerceptionFrontend.from_config(config)
    img = camera(2, 720, 1280)
    rgb = front(Frame(img, 0.0))
    assert rgb.navigability.shape == (3, 4)
    assert front.familiarity.settings.capacity == 10 and front.familiarity.size == 10
    front.reset_mission()
    bgr = front(Frame(np.ascontiguousarray(img[:, :, ::-1]), 0.0, ColorOrder.BGR))
    np.testing.assert_allclose(bgr.navigability, rgb.navigability, atol=1e-6)


def test_target_database_file_from_config(tiny_clip_onnx: Path, tmp_path: Path) -> None:
    db = tmp_path / "mug.yaml"
    db.write_text(
        "positive: {templates: ['a photo of <target>']}\n"
        "negative: {templates: ['a photo of a {box|mug|table}']}\n"
    )
    config = rover_config(tiny_clip_onnx, tmp_path, prompts=f", target: '{db}'")
    front = PerceptionFrontend.from_config(config, "a blue mug")
    assert front.target.database.positive == ("a photo of a blue mug",)
    assert front.target.database.negative == ("a photo of a box", "a photo of a table")


def test_non_finite_embeddings_score_neutral_and_are_not_memorised(
    tiny_clip_onnx: Path, tmp_path: Path, monkeypatch
) -> None:
    front = PerceptionFrontend.from_config(rover_config(tiny_clip_onnx, tmp_path), "a ball")
    real = OrtEncoder.encode_images

    def glitch(self, batch):
        out = real(self, batch)
        out[2] = np.nan
        return out

    monkeypatch.setattr(OrtEncoder, "encode_images", glitch)
    perception = front(Frame(camera(), 0.0))
    assert np.all(np.isfinite(perception.navigability)) and np.all(np.isfinite(perception.target))
    assert perception.navigability[0, 2] == 0.0 and perception.target[0, 2] == 0.0
    assert front.bad_tiles == 1 and front.familiarity.size == 5
