"""The paper's metrics: success rate R, inverse path length L, SPL, and EPS.

For trial i with path length p_i (inf = failure) on a pair with baseline D (the wave
front's first arrival) and geodesic G (shortest path on the grid):

- ``L_i = D / p_i`` (inverse relative distance), ``R = N_s / N``,
  ``mean L`` = mean of ``L_i`` over the successes;
- ``SPL = 1/N sum_i S_i l_i / max(p_i, l_i)`` (Anderson et al. 2018), with ``l = D`` (the
  paper: then SPL = R * mean L where every p_i > D) and with ``l = G``; never above 1;
- randomised methods are also read at a chosen success rate (the paper's 50 % and 80 %):
  the failure limit is lowered to the normalised length ``p / D`` at which exactly that
  share of all trials has succeeded, and the rest counts as failed;
- EPS: ``f1(EPS) = f2(mean L) f3(R)``, ``f_n(x) = k_n x^p_n + t_n``, nine numbers per map
  fitted to the random walk's R-vs-L curve (EPS = 0) and ``f1(1) = f2(1) f3(1)``.

Samples carry weights so that one wave-front run (a distribution of arrival distances)
and N trajectory trials go through the same formulas. docs/eval.md derives the EPS fit.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from rover_fw.eval.trial import TrialResult

PairKey = tuple[str, str]  # (source name, target name)


@dataclass(frozen=True)
class Samples:
    """Trials as arrays: path (inf = failed), baseline D, geodesic G, weight (1 a trial)."""

    path_m: np.ndarray
    baseline_m: np.ndarray
    geodesic_m: np.ndarray
    weight: np.ndarray

    @classmethod
    def of(
        cls,
        path_m: Iterable[float],
        baseline_m: Iterable[float] | float,
        geodesic_m: Iterable[float] | float | None = None,
        weight: Iterable[float] | None = None,
    ) -> Samples:
        p = np.asarray(list(path_m), dtype=float)
        d = np.broadcast_to(np.asarray(baseline_m, dtype=float), p.shape).copy()
        g = d if geodesic_m is None else np.asarray(geodesic_m, dtype=float)
        w = np.ones_like(p) if weight is None else np.asarray(list(weight), dtype=float)
        return cls(p, d, np.broadcast_to(g, p.shape).copy(), w)

    @property
    def success(self) -> np.ndarray:
        return np.isfinite(self.path_m)

    @property
    def inverse(self) -> np.ndarray:
        """``L_i = D / p_i``; 0 for a failure."""
        with np.errstate(divide="ignore"):
            return np.where(self.success, self.baseline_m / self.path_m, 0.0)


def samples_from_results(
    results: Iterable[TrialResult],
    baseline_m: Mapping[PairKey, float],
    geodesic_m: Mapping[PairKey, float] | None = None,
) -> Samples:
    """Samples of trial results; a wave-front result (``extra['arrival_bins_m']``) becomes
    its arrival distribution: one sample per bin weighted by its mass, plus the mass that
    never arrived as a failure, so each run weighs 1 like a trial."""
    p, d, g, w = [], [], [], []
    for r in results:
        key = (r.spec.source, r.spec.target)
        base = baseline_m[key]
        geo = geodesic_m[key] if geodesic_m is not None else base
        bins = r.extra.get("arrival_bins_m")
        if bins is not None:
            mass = np.asarray(r.extra["arrival_mass"], dtype=float)
            mass = mass / max(1.0, float(mass.sum()))
            lengths, weights = [*bins, math.inf], [*mass.tolist(), max(0.0, 1.0 - mass.sum())]
        else:
            lengths, weights = [r.path_length_m if r.success else math.inf], [1.0]
        p += lengths
        w += weights
        d += [base] * len(lengths)
        g += [geo] * len(lengths)
    return Samples.of(p, d, g, w)


def first_arrivals(results: Iterable[TrialResult]) -> dict[PairKey, float]:
    """``D_baseline`` of each pair from its wave-front results (``extra['first_arrival_m']``)."""
    return {
        (r.spec.source, r.spec.target): float(r.extra["first_arrival_m"])
        for r in results
        if r.extra.get("first_arrival_m") is not None
    }


@dataclass(frozen=True)
class Summary:
    """R, mean L (and its std) and the two SPLs of a set of samples."""

    trials: float  # total weight N
    success_rate: float  # R
    mean_inverse_length: float  # mean L over successes (nan without any)
    std_inverse_length: float
    spl_baseline: float  # SPL with l = D_baseline
    spl_geodesic: float  # SPL with l = geodesic
    limit: float = math.inf  # the normalised length p / D past which a trial failed


def spl(success: np.ndarray, path_m: np.ndarray, shortest_m: np.ndarray) -> float:
    """Anderson et al.'s SPL: mean of ``S_i l_i / max(p_i, l_i)``; at most 1."""
    s = np.asarray(success, dtype=bool)
    return float(np.sum(_spl_terms(s, path_m, shortest_m)) / max(s.size, 1))


def _spl_terms(success: np.ndarray, path_m: np.ndarray, shortest_m: np.ndarray) -> np.ndarray:
    p, short = np.asarray(path_m, dtype=float), np.asarray(shortest_m, dtype=float)
    term = np.zeros_like(p)
    term[success] = short[success] / np.maximum(p[success], short[success])
    return term


def summarize(samples: Samples, success_rate: float | None = None) -> Summary | None:
    """The metrics of ``samples``; with ``success_rate``, read at that rate (see the module
    doc), or None where fewer trials than that ever succeed."""
    s = samples
    ok = s.success.copy()
    w = s.weight.copy()
    limit = math.inf
    if success_rate is not None:
        cut = _cut_at_rate(s, success_rate)
        if cut is None:
            return None
        ok, w, limit = cut
    n = float(np.sum(s.weight))
    ws = float(np.sum(w[ok]))
    inv = s.inverse
    mean = float(np.sum(w[ok] * inv[ok]) / ws) if ws > 0 else math.nan
    std = float(math.sqrt(np.sum(w[ok] * (inv[ok] - mean) ** 2) / ws)) if ws > 0 else math.nan
    return Summary(
        trials=n,
        success_rate=ws / n,
        mean_inverse_length=mean,
        std_inverse_length=std,
        spl_baseline=float(np.sum(w * _spl_terms(ok, s.path_m, s.baseline_m)) / n),
        spl_geodesic=float(np.sum(w * _spl_terms(ok, s.path_m, s.geodesic_m)) / n),
        limit=limit,
    )


def _cut_at_rate(s: Samples, rate: float) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Successes (and weights) left when failing every trial past the normalised length
    at which ``rate`` of the total weight has succeeded; a sample on the cut keeps part."""
    n = float(np.sum(s.weight))
    norm = np.where(s.success, s.path_m / s.baseline_m, math.inf)
    order = np.argsort(norm, kind="stable")
    before = np.concatenate([[0.0], np.cumsum(s.weight[order])[:-1]])
    need = rate * n
    keep = np.clip(need - before, 0.0, s.weight[order])
    reached = float(np.sum(keep[np.isfinite(norm[order])]))
    if reached < need * (1 - 1e-9):
        return None
    w = np.zeros_like(s.weight)
    w[order] = keep
    ok = s.success & (w > 0)
    last = order[np.flatnonzero(keep > 0)[-1]] if need > 0 else order[0]
    return ok, w, float(norm[last])


def success_curve(samples: Samples) -> tuple[np.ndarray, np.ndarray]:
    """The R-vs-mean-L curve of raising the failure limit: sample k (in order of ``p / D``)
    gives R = its cumulative weight / N and mean L of the successes up to it."""
    s = samples
    inv = s.inverse
    order = np.argsort(-inv, kind="stable")
    order = order[s.success[order]]
    cw = np.cumsum(s.weight[order])
    return cw / float(np.sum(s.weight)), np.cumsum(s.weight[order] * inv[order]) / cw


# --- EPS -------------------------------------------------------------------------------


@dataclass(frozen=True)
class EpsModel:
    """``f1(EPS) = f2(L) f3(R)`` with ``f_n(x) = k_n x^p_n + t_n``; ``H`` rows
    ``[k_n, t_n, p_n]``."""

    H: np.ndarray  # 3 x 3

    def f(self, n: int, x: np.ndarray | float) -> np.ndarray:
        k, t, p = self.H[n - 1]
        return k * np.power(np.asarray(x, dtype=float), p) + t

    def eps(self, success_rate: np.ndarray | float, mean_l: np.ndarray | float) -> np.ndarray:
        """EPS of (R, mean L) points: 0 on the random walk's curve, 1 at (1, 1); below the
        random walk it is negative."""
        k1, t1, p1 = self.H[0]
        u = (self.f(2, mean_l) * self.f(3, success_rate) - t1) / k1
        return np.sign(u) * np.power(np.abs(u), 1.0 / p1)

    def curve(self, eps: float, success_rate: np.ndarray) -> np.ndarray:
        """Mean L along the line of constant ``eps`` at each R (nan where none)."""
        k2, t2, p2 = self.H[1]
        base = (self.f(1, eps) / self.f(3, success_rate) - t2) / k2
        with np.errstate(invalid="ignore"):
            return np.where(base >= 0, np.power(np.maximum(base, 0.0), 1.0 / p2), np.nan)


# prior centre and weight of the two parameters the EPS = 0 curve hardly fixes (docs/eval.md)
EPS_PRIOR = {"t2": 0.0, "p2": 1.0}
EPS_PRIOR_WEIGHT = 1e-2


def fit_eps(success_rate: np.ndarray, mean_l: np.ndarray, p1: float = 1.0) -> EpsModel:
    """Fit the nine EPS parameters of a map to its random-walk curve (EPS = 0).

    Gauge ``f2(1) = f3(1) = 1`` (the product is only defined up to two scales) and the
    boundary condition ``f1(1) = f2(1) f3(1)`` give ``k_n = 1 - t_n``; ``p1`` (how EPS is
    spaced between its two ends) is not seen by EPS = 0 data and is fixed; the other five
    (t1, t2, p2, t3, p3) are a least-squares fit of ``L`` on the curve, with a weak prior
    on t2, p2. See docs/eval.md."""
    r = np.asarray(success_rate, dtype=float)
    big_l = np.asarray(mean_l, dtype=float)
    ok = (r > 0) & (big_l > 0) & np.isfinite(r) & np.isfinite(big_l)
    order = np.argsort(r[ok], kind="stable")
    r, big_l = r[ok][order], big_l[ok][order]
    if r.size < 5:
        raise ValueError(f"need at least 5 points of the random-walk curve, got {r.size}")
    if r.size > 200:  # evenly in R, so a dense low-R end does not dominate
        idx = np.unique(np.searchsorted(r, np.linspace(r[0], r[-1], 200)).clip(0, r.size - 1))
        r, big_l = r[idx], big_l[idx]

    def model(theta: np.ndarray) -> EpsModel:
        t1, t2, p2, t3, p3 = theta
        return EpsModel(np.array([[1 - t1, t1, p1], [1 - t2, t2, p2], [1 - t3, t3, p3]]))

    def residuals(theta: np.ndarray) -> np.ndarray:
        fit = model(theta).curve(0.0, r)
        miss = np.where(np.isfinite(fit), fit - big_l, 10.0)
        prior = EPS_PRIOR_WEIGHT * (theta[1:3] - [EPS_PRIOR["t2"], EPS_PRIOR["p2"]])
        return np.concatenate([miss / math.sqrt(r.size), prior])

    t1_0 = float(np.clip(big_l[-1] * r[-1], 1e-3, 0.9))
    theta0 = np.array([t1_0, 0.0, 1.0, 0.3, 1.0])
    lower = [1e-6, -0.9, 0.05, 1e-6, 0.05]
    upper = [0.999, 0.9, 20.0, 0.999, 20.0]
    sol = least_squares(residuals, theta0, bounds=(lower, upper), x_scale="jac")
    return model(sol.x)
