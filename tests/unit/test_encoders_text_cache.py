"""Text-embedding cache: keyed by model, weights and prompt; a warm start encodes no text."""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from hal.tiles import InputSpec
from rover_fw.perception.encoders.base import Encoder, ModelInfo, unit_rows
from rover_fw.perception.text_cache import TextEmbeddingCache


class CountingEncoder(Encoder):
    """Deterministic text vectors from a hash of (weights, text); counts what it encodes."""

    def __init__(self, weights: str = "w1", precision: str = "fp32") -> None:
        self.info = ModelInfo("toy", weights, 16, InputSpec(size=(8, 8)))
        self.text_precision = precision
        self.calls: list[list[str]] = []

    def encode_images(self, batch: np.ndarray) -> np.ndarray:
        raise AssertionError("not used")

    def encode_texts(self, texts: Sequence[str]) -> np.ndarray:
        self.calls.append(list(texts))
        seeds = [
            int(hashlib.sha256(f"{self.info.weights_id}:{t}".encode()).hexdigest()[:8], 16)
            for t in texts
        ]
        return unit_rows(np.stack([np.random.default_rng(s).normal(size=16) for s in seeds]))


PROMPTS = ["a photo of a clear floor", "a cluttered space", "a photo of a wall"]


def test_warm_start_encodes_no_text(tmp_path: Path) -> None:
    cold_encoder = CountingEncoder()
    cold = TextEmbeddingCache(tmp_path).embed(cold_encoder, PROMPTS)
    assert cold_encoder.calls == [PROMPTS]  # one batched call for all missing prompts
    warm_encoder = CountingEncoder()  # a new process: fresh encoder and cache objects
    warm_cache = TextEmbeddingCache(tmp_path)
    warm = warm_cache.embed(warm_encoder, PROMPTS)
    assert warm_encoder.calls == [] and warm_cache.encoded == 0
    np.testing.assert_array_equal(warm, cold)


def test_only_new_prompts_are_encoded_and_order_is_kept(tmp_path: Path) -> None:
    enc = CountingEncoder()
    cache = TextEmbeddingCache(tmp_path)
    cache.embed(enc, PROMPTS[:2])
    out = cache.embed(enc, [PROMPTS[2], PROMPTS[0], PROMPTS[2]])
    assert enc.calls == [PROMPTS[:2], [PROMPTS[2]]]
    np.testing.assert_array_equal(out[0], out[2])
    np.testing.assert_array_equal(out[1], cache.embed(enc, [PROMPTS[0]])[0])
    assert cache.embed(enc, []).shape == (0, 16)


def test_other_weights_or_precision_get_their_own_entries(tmp_path: Path) -> None:
    TextEmbeddingCache(tmp_path).embed(CountingEncoder("w1"), PROMPTS)
    for enc in (CountingEncoder("w2"), CountingEncoder("w1", precision="fp16")):
        TextEmbeddingCache(tmp_path).embed(enc, PROMPTS)
        assert enc.calls == [PROMPTS], enc.cache_id
    assert len(list(tmp_path.glob("*.npz"))) == 3


def test_corrupt_cache_file_is_rebuilt_not_fatal(tmp_path: Path) -> None:
    enc = CountingEncoder()
    cache = TextEmbeddingCache(tmp_path)
    cache.embed(enc, PROMPTS)
    path = cache.path_for(enc.cache_id)
    assert path is not None and path.is_file()
    path.write_bytes(path.read_bytes()[:100])  # truncated by a power cut
    again = CountingEncoder()
    fresh = TextEmbeddingCache(tmp_path)
    fresh.embed(again, PROMPTS)
    assert again.calls == [PROMPTS] and fresh.corrupt_files == 1
    third = CountingEncoder()
    TextEmbeddingCache(tmp_path).embed(third, PROMPTS)
    assert third.calls == []  # rebuilt file is good again


def test_memory_only_cache_and_bad_encoder_output(tmp_path: Path) -> None:
    enc = CountingEncoder()
    cache = TextEmbeddingCache(None)
    cache.embed(enc, PROMPTS)
    cache.embed(enc, PROMPTS)
    assert len(enc.calls) == 1 and not list(tmp_path.iterdir())

    class Broken(CountingEncoder):
        def encode_texts(self, texts: Sequence[str]) -> np.ndarray:
            return np.zeros((1, 16), np.float32)

    with pytest.raises(ValueError, match=r"returned \(1, 16\) for 3 prompts"):
        TextEmbeddingCache(None).embed(Broken(), PROMPTS)
