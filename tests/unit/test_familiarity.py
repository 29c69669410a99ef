"""Familiarity memory: thresholds, the paper's merges, no same-frame matches, decay, persistence."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hal.perception import Embedded
from rover_fw.config import load_config_text
from rover_fw.middleware.familiarity import (
    FamiliarityError,
    FamiliarityMiddleware,
    FamiliaritySettings,
)

D = 32


def unit(x: np.ndarray) -> np.ndarray:
    return (x / np.linalg.norm(x, axis=-1, keepdims=True)).astype(np.float32)


def places(n: int, seed: int = 0) -> np.ndarray:
    """n nearly orthogonal unit vectors (distinct places)."""
    return unit(np.random.default_rng(seed).normal(size=(n, D)))


def frame(vectors: np.ndarray, t: float, std: float = 30.0, rows: int = 2, cols: int = 3):
    return Embedded(
        vectors.astype(np.float32), np.full(len(vectors), std, np.float32), rows, cols, t
    )


def near(v: np.ndarray, cos: float, seed: int = 1) -> np.ndarray:
    """A unit vector at cosine ``cos`` from the unit vector ``v``."""
    r = np.random.default_rng(seed).normal(size=v.shape)
    r -= (r @ v) * v
    return unit(cos * v + np.sqrt(1 - cos**2) * unit(r))


def test_first_sight_is_unfamiliar_and_a_revisit_is_familiar() -> None:
    mem = FamiliarityMiddleware(D, FamiliaritySettings(half_life_s=None))
    tiles = places(6)
    first = mem.score(frame(tiles, 0.0))
    assert first.shape == (2, 3) and np.all(first == 0.0)
    assert mem.size == 6
    again = mem.score(frame(tiles, 5.0))  # after familiarity.settle_s (3 s)
    np.testing.assert_allclose(again, 1.0, atol=1e-6)
    assert mem.size == 6  # merged, not re-inserted
    np.testing.assert_array_equal(mem.counts, 2)


def test_score_ramps_from_floor_to_threshold() -> None:
    st = FamiliaritySettings(threshold=0.9, floor=0.7, half_life_s=None)
    mem = FamiliarityMiddleware(D, st)
    base = places(1)[0]
    mem.score(frame(base[None], 0.0, rows=1, cols=1))
    for cos, expected in ((0.95, 1.0), (0.9, 1.0), (0.8, 0.5), (0.7, 0.0), (0.5, 0.0)):
        got = mem.query(frame(near(base, cos)[None], 5.0, rows=1, cols=1))
        assert got[0, 0] == pytest.approx(expected, abs=1e-4), cos


def test_tiles_of_one_frame_never_match_each_other() -> None:
    mem = FamiliarityMiddleware(D, FamiliaritySettings(half_life_s=None))
    same = np.repeat(places(1), 6, axis=0)  # six identical tiles (a uniform corridor)
    assert np.all(mem.score(frame(same, 0.0)) == 0.0)
    assert mem.size == 6  # each a place of its own: none was matched within the frame
    assert np.all(mem.score(frame(same, 5.0)) == 1.0)  # a later frame does match them


def test_a_place_scores_only_once_it_has_settled() -> None:
    """The frame just before shows nearly the same view: that is not "explored before"."""
    mem = FamiliarityMiddleware(D, FamiliaritySettings(half_life_s=None, settle_s=3.0))
    tiles = places(6)
    mem.score(frame(tiles, 0.0))
    for t in (0.1, 1.0, 2.9):  # merged into the places of t = 0, but they do not count yet
        assert np.all(mem.score(frame(tiles, t)) == 0.0)
    assert mem.size == 6 and np.all(mem.counts == 4)
    np.testing.assert_allclose(mem.score(frame(tiles, 3.0)), 1.0, atol=1e-6)
    fresh = FamiliarityMiddleware(D, FamiliaritySettings(half_life_s=None, settle_s=0.0))
    fresh.score(frame(tiles, 0.0))
    np.testing.assert_allclose(fresh.score(frame(tiles, 0.1)), 1.0, atol=1e-6)


def test_count_merge_is_the_running_mean() -> None:
    mem = FamiliarityMiddleware(D, FamiliaritySettings(threshold=0.5, floor=0.0, half_life_s=None))
    base = places(1)[0]
    views = [near(base, 0.95, seed=s) for s in range(4)]
    for t, v in enumerate(views):
        mem.score(frame(v[None], float(t), rows=1, cols=1))
    assert mem.size == 1 and mem.counts[0] == 4
    np.testing.assert_allclose(mem.vectors[0], np.mean(views, axis=0), atol=1e-6)


def test_rolling_merge_uses_lambda() -> None:
    lam = 0.25
    st = FamiliaritySettings(
        threshold=0.5, floor=0.0, merge="rolling", rolling_lambda=lam, half_life_s=None
    )
    mem = FamiliarityMiddleware(D, st)
    base = places(1)[0]
    views = [near(base, 0.95, seed=s) for s in range(4)]
    expected = views[0].astype(np.float64)
    for t, v in enumerate(views):
        mem.score(frame(v[None], float(t), rows=1, cols=1))
        if t:
            expected = (1 - lam) * expected + lam * v
    np.testing.assert_allclose(mem.vectors[0], expected, atol=1e-6)


def test_unknown_tiles_become_new_places() -> None:
    mem = FamiliarityMiddleware(D, FamiliaritySettings(half_life_s=None))
    mem.score(frame(places(6, seed=1), 0.0))
    mem.score(frame(places(6, seed=2), 1.0))
    assert mem.size == 12


def test_feature_poor_tiles_are_scored_but_not_memorised() -> None:
    mem = FamiliarityMiddleware(D, FamiliaritySettings(min_std=4.0, half_life_s=None))
    tiles = places(6)
    std = np.array([1.0, 30, 30, 30, 30, 30], np.float32)
    mem.score(Embedded(tiles, std, 2, 3, 0.0))
    assert mem.size == 5
    assert mem.query(frame(tiles, 1.0))[0, 0] == 0.0


def test_strength_halves_each_half_life_and_weak_places_are_forgotten() -> None:
    st = FamiliaritySettings(half_life_s=10.0, min_strength=0.1)
    mem = FamiliarityMiddleware(D, st)
    tile = places(1)
    mem.score(frame(tile, 0.0, rows=1, cols=1))
    assert mem.query(frame(tile, 10.0, rows=1, cols=1))[0, 0] == pytest.approx(0.5, abs=1e-6)
    assert mem.query(frame(tile, 20.0, rows=1, cols=1))[0, 0] == pytest.approx(0.25, abs=1e-6)
    mem.score(frame(places(1, seed=9), 40.0, rows=1, cols=1))  # strength 1/16 < 0.1: forgotten
    assert mem.size == 1 and mem.forgotten == 1
    assert mem.query(frame(tile, 40.0, rows=1, cols=1))[0, 0] == 0.0


def test_revisiting_refreshes_a_place() -> None:
    mem = FamiliarityMiddleware(D, FamiliaritySettings(half_life_s=10.0))
    tile = places(1)
    mem.score(frame(tile, 0.0, rows=1, cols=1))
    mem.score(frame(tile, 10.0, rows=1, cols=1))  # seen again at t=10
    assert mem.query(frame(tile, 20.0, rows=1, cols=1))[0, 0] == pytest.approx(0.5, abs=1e-6)


def test_capacity_bounds_a_long_mission_and_evicts_the_oldest() -> None:
    st = FamiliaritySettings(capacity=50, half_life_s=None)
    mem = FamiliarityMiddleware(D, st)
    rng = np.random.default_rng(4)
    first = None
    for t in range(2000):  # 12000 tiles of ever new places
        tiles = unit(rng.normal(size=(6, D)))
        first = tiles if first is None else first
        scores = mem.score(frame(tiles, float(t)))
        assert mem.size <= 50
    assert mem.evicted == 2000 * 6 - 50
    assert np.all(scores == 0.0)  # new places still read as new: no saturation
    assert mem.query(frame(first, 2000.0)).max() < 0.5  # the oldest places were evicted


def test_decay_keeps_a_repetitive_world_from_saturating() -> None:
    """Few distinct views seen over and over: without decay everything ends familiar."""
    rng = np.random.default_rng(5)
    world = unit(rng.normal(size=(40, D)))
    kept = {}
    for half_life in (None, 30.0):
        mem = FamiliarityMiddleware(D, FamiliaritySettings(half_life_s=half_life, min_strength=0.2))
        for t in range(0, 600, 2):  # the rover sweeps the first half of the world early on
            idx = rng.integers(0, 20, 6) if t < 200 else rng.integers(20, 40, 6)
            mem.score(frame(world[idx], float(t)))
        kept[half_life] = float(mem.query(frame(world[:6], 600.0)).mean())
    assert kept[None] == pytest.approx(1.0)  # saturated: the early places still count as known
    assert kept[30.0] == 0.0  # faded: the robot may go back there


def test_reset_forgets_everything() -> None:
    mem = FamiliarityMiddleware(D)
    mem.score(frame(places(6), 0.0))
    mem.reset()
    assert mem.size == 0
    assert np.all(mem.score(frame(places(6), 1.0)) == 0.0)


def test_save_and_load_round_trip(tmp_path: Path) -> None:
    mem = FamiliarityMiddleware(D, FamiliaritySettings(half_life_s=None))
    tiles = places(6)
    mem.score(frame(tiles, 0.0))
    mem.score(frame(tiles, 1.0))
    path = tmp_path / "places.npz"
    mem.save(path, model_id="ViT-B-32@abc")
    back = FamiliarityMiddleware.load(path, FamiliaritySettings(half_life_s=None), "ViT-B-32@abc")
    assert back.size == 6
    np.testing.assert_array_equal(back.vectors, mem.vectors)
    np.testing.assert_array_equal(back.counts, mem.counts)
    np.testing.assert_allclose(back.query(frame(tiles, 2.0)), 1.0, atol=1e-6)
    small = FamiliarityMiddleware.load(path, FamiliaritySettings(capacity=4, half_life_s=None))
    assert small.size == 4
    data = dict(np.load(path))
    assert set(data) == {"format", "model_id", "vectors", "counts", "seen", "threshold", "merge"}


def test_load_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(FamiliarityError, match=r"absent.npz: no such familiarity database"):
        FamiliarityMiddleware.load(tmp_path / "absent.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(FamiliarityError, match=r"junk.npz: not a familiarity database"):
        FamiliarityMiddleware.load(junk)
    mem = FamiliarityMiddleware(D)
    mem.score(frame(places(6), 0.0))
    path = tmp_path / "m.npz"
    mem.save(path, model_id="A@1")
    with pytest.raises(FamiliarityError, match="made with model A@1, running B@2"):
        FamiliarityMiddleware.load(path, model_id="B@2")


def test_bad_settings_and_dimensions() -> None:
    with pytest.raises(ValueError, match="floor"):
        FamiliaritySettings(threshold=0.5, floor=0.6)
    with pytest.raises(ValueError, match="merge"):
        FamiliaritySettings(merge="max")  # type: ignore[arg-type]
    mem = FamiliarityMiddleware(D)
    with pytest.raises(ValueError, match="D=16"):
        mem.score(frame(unit(np.ones((6, 16))), 0.0))
    with pytest.raises(ValueError, match="floor"):
        load_config_text("familiarity: {threshold: 0.5, floor: 0.6}")
