"""The sweep's tables: per pair (path length per method) and overall (the paper's metrics).

Both are built from the results alone (``results.jsonl``), in Markdown for people and
CSV for scripts. The per-pair table gives each method's mean +- std path length over its
successful trials and marks failures; every VL-Explore cell links its missions' report
folders. The overall table gives R, mean L and SPL against ``D_baseline`` (the wave
front's first arrival, as in the paper) and against the geodesic, and EPS; the map
traversal methods, whose R is set by where the failure limit is drawn, are also read at
R = 50 % and 80 % (the paper's Table 4). Metric definitions: rover_fw/eval/metrics.py.
Firmware methods (VL-Explore and its ablations) also get their missions' ground truth:
body contacts, revisits and LiDAR kill-switch halts per 10 m (:class:`FirmwareStats`).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rover_fw.eval.baselines import BaselineSettings
from rover_fw.eval.baselines.wave_front import first_arrival_m
from rover_fw.eval.grid import EvalGrid, Pair
from rover_fw.eval.methods import TRAVERSAL
from rover_fw.eval.metrics import (
    EpsModel,
    PairKey,
    Samples,
    Summary,
    fit_eps,
    samples_from_results,
    success_curve,
    summarize,
)
from rover_fw.eval.trial import TrialResult

READ_AT = (0.5, 0.8)  # success rates the traversal methods are also read at
EPS_REFERENCE = "random_walk"  # EPS = 0 is fitted to this method's R-vs-L curve


@dataclass(frozen=True)
class PairCell:
    """One method on one pair: its trials' path lengths (successes only) and reports."""

    pair: Pair
    method: str
    trials: int
    lengths_m: list[float]
    reports: list[str] = field(default_factory=list)  # report folders, relative to OUT

    @property
    def failures(self) -> int:
        return self.trials - len(self.lengths_m)

    @property
    def mean_m(self) -> float:
        return float(np.mean(self.lengths_m)) if self.lengths_m else math.nan

    @property
    def std_m(self) -> float:
        return float(np.std(self.lengths_m)) if self.lengths_m else math.nan


@dataclass(frozen=True)
class FirmwareStats:
    """What only a firmware mission measures, over a method's trials (docs/eval.md)."""

    contacts: int  # blocked simulation steps, all trials together
    episodes: int  # contact episodes (a slide along a wall is one)
    revisits: float  # mean share of the path driven over cells already driven
    halts_per_10m: float  # kill-switch halts per 10 m, over all the metres driven

    @classmethod
    def of(cls, results: Sequence[TrialResult]) -> FirmwareStats | None:
        """``None`` when no result carries a mission's figures (a baseline)."""
        mine = [r.extra for r in results if "revisits" in r.extra]
        if not mine:
            return None
        driven = sum(float(e["driven_m"]) for e in mine)
        halts = sum(int(e["proximity_halts"]) for e in mine)
        shares = [float(e["revisits"]) for e in mine if math.isfinite(float(e["revisits"]))]
        return cls(
            contacts=sum(int(e["contacts"]) for e in mine),
            episodes=sum(int(e["contact_episodes"]) for e in mine),
            revisits=float(np.mean(shares)) if shares else math.nan,
            halts_per_10m=10.0 * halts / driven if driven > 0 else math.nan,
        )


@dataclass(frozen=True)
class OverallRow:
    method: str
    read_at: float | None  # None: as run; else the success rate it was read at
    summary: Summary
    eps: float  # nan without an EPS model
    firmware: FirmwareStats | None = None  # firmware methods, as run

    @property
    def label(self) -> str:
        return self.method if self.read_at is None else f"{self.method} @ R={self.read_at:.0%}"


@dataclass
class Evaluation:
    """Everything the tables and plots show, computed once from the results."""

    methods: list[str]
    pairs: list[Pair]
    results: list[TrialResult]
    baseline_m: dict[PairKey, float]
    geodesic_m: dict[PairKey, float]
    cells: list[PairCell] = field(default_factory=list)
    overall: list[OverallRow] = field(default_factory=list)
    eps_model: EpsModel | None = None
    eps_note: str = ""  # how EPS was fitted, or why it is missing

    def of(self, method: str, pair: Pair | None = None) -> list[TrialResult]:
        """The results of one method (on one pair)."""
        return [
            r
            for r in self.results
            if r.spec.method == method
            and (pair is None or (r.spec.source, r.spec.target) == (pair.source, pair.target))
        ]

    def samples(self, method: str) -> Samples | None:
        """The metrics' samples of a method, on the pairs the wave front reached."""
        mine = [
            r
            for r in self.of(method)
            if math.isfinite(self.baseline_m.get((r.spec.source, r.spec.target), math.inf))
        ]
        return samples_from_results(mine, self.baseline_m, self.geodesic_m) if mine else None


def evaluate(
    results: Sequence[TrialResult],
    grid: EvalGrid,
    pairs: Sequence[Pair],
    methods: Sequence[str],
    settings: BaselineSettings | None = None,
) -> Evaluation:
    """The per-pair cells and overall rows of ``results`` on ``grid``.

    ``D_baseline`` of each pair is the wave front's first arrival, run here up to that
    arrival (the wave-front method need not be in the sweep); pairs it never reaches
    have no metrics."""
    settings = settings or BaselineSettings()
    ev = Evaluation(
        list(methods),
        list(pairs),
        list(results),
        baseline_m={
            (p.source, p.target): first_arrival_m(grid, p.source_xy, p.target_xy, settings)
            for p in pairs
        },
        geodesic_m={(p.source, p.target): grid.geodesic_m(p.source_xy, p.target_xy) for p in pairs},
    )
    ev.cells = [_cell(ev, pair, m) for pair in pairs for m in methods]
    ev.eps_model, ev.eps_note = _eps_model(ev)
    for method in methods:
        samples = ev.samples(method)
        for rate in (None, *(READ_AT if method in TRAVERSAL else ())) if samples else ():
            summary = summarize(samples, rate)
            if summary is not None:
                firmware = FirmwareStats.of(ev.of(method)) if rate is None else None
                eps = _eps(ev.eps_model, summary)
                ev.overall.append(OverallRow(method, rate, summary, eps, firmware))
    return ev


def _eps(model: EpsModel | None, s: Summary) -> float:
    if model is None or s.success_rate <= 0:
        return math.nan
    return float(model.eps(s.success_rate, s.mean_inverse_length))


def _cell(ev: Evaluation, pair: Pair, method: str) -> PairCell:
    mine = sorted(ev.of(method, pair), key=lambda r: r.spec.seed)
    return PairCell(
        pair,
        method,
        len(mine),
        [r.path_length_m for r in mine if r.success],
        [str(r.extra["report_dir"]) for r in mine if "report_dir" in r.extra],
    )


def _eps_model(ev: Evaluation) -> tuple[EpsModel | None, str]:
    samples = ev.samples(EPS_REFERENCE)
    if samples is None:
        return None, f"no EPS: it needs {EPS_REFERENCE} trials"
    try:
        model = fit_eps(*success_curve(samples))
    except ValueError as exc:
        return None, f"no EPS: {exc}"
    return model, f"EPS = 0 fitted to the {EPS_REFERENCE} curve ({samples.weight.sum():g} trials)"


# --- writing ---------------------------------------------------------------------------


def _num(value: float, digits: int = 3) -> str:
    return f"{value:.{digits}f}" if math.isfinite(value) else "n/a"


def _pair_name(pair: Pair) -> str:
    return f"{pair.source} -> {pair.target}"


def cell_text(cell: PairCell) -> str:
    """``mean ± std`` over the successes, failures marked ``✗ k/n``, reports linked."""
    if cell.trials == 0:
        return "-"
    if not cell.lengths_m:
        text = f"✗ all {cell.trials} failed"
    else:
        text = f"{cell.mean_m:.2f}"
        if len(cell.lengths_m) > 1:
            text += f" ± {cell.std_m:.2f}"
        if cell.failures:
            text += f" (✗ {cell.failures}/{cell.trials})"
    links = " ".join(f"[{i}]({path}/report.md)" for i, path in enumerate(cell.reports, start=1))
    return f"{text} {links}".strip()


def _markdown(title: str, note: str, head: list[str], rows: list[list[str]]) -> str:
    lines = [f"# {title}", "", note, "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _write_csv(path: Path, head: list[str], rows: list[list[object]]) -> None:
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(head)
        writer.writerows(rows)


def per_pair_markdown(ev: Evaluation) -> str:
    by_key = {(c.pair, c.method): c for c in ev.cells}
    rows = [
        [
            _pair_name(pair),
            _num(ev.baseline_m[pair.source, pair.target], 2),
            _num(ev.geodesic_m[pair.source, pair.target], 2),
            *(cell_text(by_key[pair, m]) for m in ev.methods),
        ]
        for pair in ev.pairs
    ]
    note = (
        "Mean ± std over the successful trials; ✗ k/n: k of n trials failed. "
        "VL-Explore cells link each mission's report."
    )
    head = ["pair", "D_baseline [m]", "geodesic [m]", *ev.methods]
    return _markdown("Path length per pair [m]", note, head, rows)


OVERALL_HEAD = ["R", "L", "L std", "SPL (D_baseline)", "SPL (geodesic)", "EPS"]
FIRMWARE_HEAD = ["contacts (episodes)", "revisits", "halts / 10 m"]


def _firmware_cells(stats: FirmwareStats | None) -> list[str]:
    if stats is None:
        return ["-"] * len(FIRMWARE_HEAD)
    revisits = f"{100 * stats.revisits:.1f} %" if math.isfinite(stats.revisits) else "n/a"
    contacts = f"{stats.contacts} ({stats.episodes})"
    return [contacts, revisits, _num(stats.halts_per_10m, 2)]


def _overall_values(row: OverallRow) -> list[float]:
    s = row.summary
    values = [s.success_rate, s.mean_inverse_length, s.std_inverse_length, s.spl_baseline]
    return [*values, s.spl_geodesic, row.eps]


def overall_markdown(ev: Evaluation) -> str:
    rows = [
        [
            row.label,
            f"{row.summary.trials:g}",
            *map(_num, _overall_values(row)),
            *_firmware_cells(row.firmware),
        ]
        for row in ev.overall
    ]
    note = (
        "R: success rate; L: mean inverse path length D_baseline / p over the successes; "
        f"SPL against D_baseline and against the geodesic; {ev.eps_note}. Firmware methods: "
        "body contacts (blocked simulation steps, and episodes), the mean share of the path "
        "driven over cells already driven, LiDAR kill-switch halts per 10 m driven."
    )
    head = ["method", "trials", *OVERALL_HEAD, *FIRMWARE_HEAD]
    return _markdown("Overall", note, head, rows)


def _firmware_csv(stats: FirmwareStats | None) -> list[object]:
    if stats is None:
        return ["", "", "", ""]
    return [stats.contacts, stats.episodes, _num(stats.revisits, 4), _num(stats.halts_per_10m, 4)]


def write_tables(ev: Evaluation, out_dir: Path) -> list[Path]:
    """``per_pair.md/.csv`` and ``overall.md/.csv`` in ``out_dir``; links are relative to it."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [out_dir / n for n in ("per_pair.md", "per_pair.csv", "overall.md", "overall.csv")]
    written[0].write_text(per_pair_markdown(ev), encoding="utf-8")
    head = ["source", "target", "method", "trials", "successes", "mean_m", "std_m"]
    rows: list[list[object]] = [
        [c.pair.source, c.pair.target, c.method, c.trials, len(c.lengths_m)]
        + [_num(v, 4) for v in (c.mean_m, c.std_m)]
        + [_num(ev.baseline_m[c.pair.source, c.pair.target], 4)]
        + [_num(ev.geodesic_m[c.pair.source, c.pair.target], 4), ";".join(c.reports)]
        for c in ev.cells
    ]
    _write_csv(written[1], [*head, "d_baseline_m", "geodesic_m", "reports"], rows)
    written[2].write_text(overall_markdown(ev), encoding="utf-8")
    head = ["method", "read_at_r", "trials", "r", "l", "l_std", "spl_baseline", "spl_geodesic"]
    rows = [
        [row.method, "" if row.read_at is None else row.read_at, f"{row.summary.trials:g}"]
        + [_num(v, 4) for v in (*_overall_values(row), row.summary.limit)]
        + _firmware_csv(row.firmware)
        for row in ev.overall
    ]
    firmware = ["contacts", "contact_episodes", "revisits", "halts_per_10m"]
    _write_csv(written[3], [*head, "eps", "length_limit", *firmware], rows)
    return written
