"""The paper's metrics: R, L, SPL (Anderson et al.), the success-rate read-out, and EPS."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rover_fw.eval.metrics import (
    EpsModel,
    Samples,
    fit_eps,
    samples_from_results,
    spl,
    success_curve,
    summarize,
)
from rover_fw.eval.trial import TrialResult, TrialSpec

INF = math.inf


def result(source: str, target: str, path: float, **extra: object) -> TrialResult:
    spec = TrialSpec("m", source, target, (0.0, 0.0), (1.0, 1.0))
    return TrialResult(spec, math.isfinite(path), path, extra=dict(extra))


def test_summary_follows_the_paper_definitions() -> None:
    s = Samples.of([10.0, 20.0, 40.0, INF], baseline_m=10.0, geodesic_m=12.0)
    out = summarize(s)
    assert out is not None
    assert out.success_rate == 0.75
    assert out.mean_inverse_length == pytest.approx((1 + 0.5 + 0.25) / 3)
    # with l = D_baseline and every p >= D: SPL = R * mean L
    assert out.spl_baseline == pytest.approx(out.success_rate * out.mean_inverse_length)
    # with l = 12 > p_0 = 10 the first term is capped at 1
    assert out.spl_geodesic == pytest.approx((1 + 12 / 20 + 12 / 40) / 4)


def test_spl_is_one_for_shortest_paths_and_never_above_one() -> None:
    lengths = np.array([3.0, 7.5, 12.0])
    assert spl(np.ones(3, bool), lengths, lengths) == pytest.approx(1.0)
    assert spl(np.ones(3, bool), lengths * 0.5, lengths) == pytest.approx(1.0)  # p < l: capped
    assert spl(np.array([True, False, True]), lengths, lengths) == pytest.approx(2 / 3)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(0.1, 1e4) | st.just(INF),
            st.floats(0.1, 100.0),
            st.floats(0.1, 100.0),
        ),
        min_size=1,
        max_size=30,
    )
)
def test_spl_never_exceeds_one(rows: list[tuple[float, float, float]]) -> None:
    p, d, g = (np.array(c) for c in zip(*rows, strict=True))
    out = summarize(Samples.of(p, d, g))
    assert out is not None
    assert 0.0 <= out.spl_baseline <= 1.0 + 1e-12
    assert 0.0 <= out.spl_geodesic <= 1.0 + 1e-12
    assert spl(np.isfinite(p), p, g) <= 1.0 + 1e-12


def test_reading_at_a_success_rate_lowers_the_failure_limit() -> None:
    # ten trials, normalised lengths 1 .. 8 and two failures
    s = Samples.of([10.0 * k for k in range(1, 9)] + [INF, INF], baseline_m=10.0)
    half = summarize(s, success_rate=0.5)
    assert half is not None
    assert half.success_rate == pytest.approx(0.5)
    assert half.mean_inverse_length == pytest.approx(np.mean(1 / np.arange(1, 6)))
    assert half.limit == 5.0
    assert half.spl_baseline == pytest.approx(0.5 * half.mean_inverse_length)
    assert summarize(s, success_rate=0.8) is not None
    assert summarize(s, success_rate=0.9) is None  # only 80 % ever succeed
    r, mean_l = success_curve(s)
    assert r.tolist() == pytest.approx([k / 10 for k in range(1, 9)])
    assert mean_l[4] == pytest.approx(half.mean_inverse_length)
    assert np.all(np.diff(mean_l) <= 1e-12)


def test_a_wave_front_run_counts_as_one_trial_of_its_arrival_distribution() -> None:
    wave = result("A", "B", 30.0, arrival_bins_m=[10.0, 20.0, 40.0], arrival_mass=[0.2, 0.3, 0.4])
    walk = result("A", "B", 20.0)
    failed = result("B", "A", INF)
    s = samples_from_results([wave, walk, failed], {("A", "B"): 10.0, ("B", "A"): 5.0})
    assert s.weight.sum() == pytest.approx(3.0)
    out = summarize(s)
    assert out is not None
    # successes: 0.9 of the wave, the walk; the wave's missing 0.1 and the failure fail
    assert out.success_rate == pytest.approx(1.9 / 3)
    expected = (0.2 * 1.0 + 0.3 * 0.5 + 0.4 * 0.25 + 1.0 * 0.5) / 1.9
    assert out.mean_inverse_length == pytest.approx(expected)
    # the cut at 30 % of the total weight: the wave's first bin (0.2), then part of the walk
    cut = summarize(s, success_rate=0.3)
    assert cut is not None and cut.limit == 2.0
    assert cut.mean_inverse_length == pytest.approx((0.2 * 1.0 + 0.7 * 0.5) / 0.9)


# --- EPS --------------------------------------------------------------------------------


def synthetic(t1: float, t3: float, p3: float, t2: float = 0.0, p2: float = 1.0) -> EpsModel:
    """A model in the fit's gauge: f2(1) = f3(1) = 1, f1(1) = 1, p1 = 1."""
    return EpsModel(np.array([[1 - t1, t1, 1.0], [1 - t2, t2, p2], [1 - t3, t3, p3]]))


def test_eps_fit_recovers_the_parameters_of_a_synthetic_random_walk_curve() -> None:
    true = synthetic(t1=0.12, t3=0.3, p3=0.8)
    r = np.linspace(0.02, 0.95, 120)
    fit = fit_eps(r, true.curve(0.0, r))
    assert fit.H[0, 1] == pytest.approx(0.12, abs=2e-3)  # t1
    assert fit.H[2, 1] == pytest.approx(0.3, abs=5e-3)  # t3
    assert fit.H[2, 2] == pytest.approx(0.8, abs=1e-2)  # p3
    assert fit.curve(0.0, r) == pytest.approx(true.curve(0.0, r), abs=1e-4)
    for eps in (0.25, 0.5, 0.75):
        assert fit.curve(eps, r) == pytest.approx(true.curve(eps, r), rel=1e-2)


def test_eps_satisfies_the_boundary_condition_and_is_zero_on_the_random_walk() -> None:
    true = synthetic(t1=0.2, t2=0.1, p2=1.4, t3=0.25, p3=0.6)
    r = np.linspace(0.05, 1.0, 80)
    noise = np.random.default_rng(1).normal(0.0, 0.002, r.size)
    fit = fit_eps(r, true.curve(0.0, r) + noise)
    # f1(1) = f2(1) f3(1): the ideal point has EPS 1; the curve for EPS 1 passes (1, 1)
    assert fit.f(1, 1.0) == pytest.approx(fit.f(2, 1.0) * fit.f(3, 1.0))
    assert float(fit.eps(1.0, 1.0)) == pytest.approx(1.0)
    assert float(fit.curve(1.0, np.array([1.0]))[0]) == pytest.approx(1.0)
    # the random walk itself scores about 0, better walks more
    assert np.abs(fit.eps(r, true.curve(0.0, r))).max() < 0.02
    assert float(fit.eps(0.5, 0.7)) > float(fit.eps(0.5, 0.45)) > 0.05  # L(0.5) = 0.30
    # lines of constant EPS lie above one another
    lines = np.array([fit.curve(e, r) for e in (0.0, 0.3, 0.6)])
    assert np.all(np.diff(lines, axis=0) > 0)


def test_eps_fit_needs_a_curve() -> None:
    with pytest.raises(ValueError, match="at least 5"):
        fit_eps(np.array([0.1, 0.2]), np.array([0.3, 0.2]))
