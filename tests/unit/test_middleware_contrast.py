"""Navigability/target contrast score: bounds, sign, drift invariance (property tests)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hal.perception import Embedded
from rover_fw.middleware.base import cosines
from rover_fw.middleware.contrast import ContrastMiddleware, contrast_scores
from rover_fw.middleware.prompts import load_database_text

sims = st.floats(-1.0, 1.0, allow_nan=False, width=32)
temperatures = st.floats(1.0, 200.0)


@st.composite
def similarity_sets(draw):
    n = draw(st.integers(1, 6))
    p = draw(st.integers(1, 12))
    m = draw(st.integers(1, 12))
    pos = draw(arrays(np.float64, (n, p), elements=sims))
    neg = draw(arrays(np.float64, (n, m), elements=sims))
    return pos, neg


@settings(max_examples=200, deadline=None)
@given(similarity_sets(), temperatures)
def test_score_is_within_minus_one_and_one(sets, tau) -> None:
    pos, neg = sets
    score = contrast_scores(pos, neg, tau)
    assert score.shape == (pos.shape[0],)
    assert np.all(np.abs(score) <= 1.0)


@settings(max_examples=200, deadline=None)
@given(similarity_sets(), temperatures, st.floats(-0.5, 0.5))
def test_score_is_unchanged_when_every_similarity_of_a_tile_shifts_alike(sets, tau, shift) -> None:
    pos, neg = sets
    shifts = shift * np.linspace(-1.0, 1.0, pos.shape[0])[:, None]  # a different drift per tile
    np.testing.assert_allclose(
        contrast_scores(pos + shifts, neg + shifts, tau),
        contrast_scores(pos, neg, tau),
        atol=1e-5,
    )


@settings(max_examples=200, deadline=None)
@given(similarity_sets(), temperatures)
def test_positive_exactly_when_the_positive_set_wins(sets, tau) -> None:
    pos, neg = sets
    score = contrast_scores(pos, neg, tau)
    mean_pos = np.exp(tau * pos).mean(axis=1)
    mean_neg = np.exp(tau * neg).mean(axis=1)
    clear = np.abs(np.log(mean_pos) - np.log(mean_neg)) > 1e-3
    assert np.all((score[clear] > 0) == (mean_pos[clear] > mean_neg[clear]))
    # the sets' roles are symmetric
    np.testing.assert_allclose(contrast_scores(neg, pos, tau), -score, atol=1e-6)


@settings(max_examples=100, deadline=None)
@given(similarity_sets(), temperatures)
def test_every_positive_above_every_negative_scores_positive(sets, tau) -> None:
    pos, neg = sets
    lifted = pos - pos.min(axis=1, keepdims=True) + neg.max(axis=1, keepdims=True) + 0.05
    assert np.all(contrast_scores(lifted, neg, tau) > 0)


@settings(max_examples=100, deadline=None)
@given(similarity_sets(), temperatures, st.integers(2, 4))
def test_set_size_does_not_bias_the_score(sets, tau, copies) -> None:
    pos, neg = sets
    np.testing.assert_allclose(
        contrast_scores(np.tile(pos, copies), neg, tau), contrast_scores(pos, neg, tau), atol=1e-5
    )
    equal = np.zeros((3, 5)), np.zeros((3, 2))  # uniform similarity: no set wins
    np.testing.assert_allclose(contrast_scores(*equal, tau), 0.0, atol=1e-7)


def test_large_temperature_tends_to_best_positive_against_best_negative() -> None:
    pos = np.array([[0.30, 0.10], [0.20, 0.21]])
    neg = np.array([[0.25, 0.29], [0.22, 0.10]])
    score = contrast_scores(pos, neg, 1e4)
    np.testing.assert_allclose(score, [1.0, -1.0], atol=1e-6)


def test_empty_set_is_an_error() -> None:
    with pytest.raises(ValueError, match="at least one prompt"):
        contrast_scores(np.zeros((2, 0)), np.zeros((2, 3)))


def _unit(x: np.ndarray) -> np.ndarray:
    return (x / np.linalg.norm(x, axis=-1, keepdims=True)).astype(np.float32)


def test_middleware_grid_follows_tile_order() -> None:
    db = load_database_text(
        "positive: {templates: ['a floor']}\nnegative: {templates: ['a wall', 'a box']}\n"
    )
    rng = np.random.default_rng(0)
    text = _unit(rng.normal(size=(3, 16)))
    mw = ContrastMiddleware(db, text[:1], text[1:], temperature=100.0)
    tiles = _unit(rng.normal(size=(6, 16)) * 0.1 + np.repeat(text[[1]], 6, axis=0))
    tiles[4] = text[0]  # the far-centre tile is the floor itself
    grid = mw.score(Embedded(tiles, np.full(6, 30.0), 2, 3, stamp=0.0))
    assert grid.shape == (2, 3) and grid.dtype == np.float32
    assert grid[1, 1] > 0.9
    assert np.all(np.delete(grid.ravel(), 4) < 0)
    with pytest.raises(ValueError, match="embeddings"):
        ContrastMiddleware(db, text[:2], text[1:])


@pytest.mark.parametrize("k", [1, 64, 65, 300])
def test_blocked_cosines_equal_the_plain_product(k: int) -> None:
    rng = np.random.default_rng(k)
    tiles, vectors = _unit(rng.normal(size=(6, 40))), _unit(rng.normal(size=(k, 40)))
    np.testing.assert_allclose(cosines(tiles, vectors), tiles @ vectors.T, atol=1e-6)
