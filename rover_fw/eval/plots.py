"""The sweep's figures: R against L with EPS lines, trajectories on the map, the ablation.

Drawn on ``matplotlib.figure.Figure`` objects (no pyplot state), like the mission report,
so they can be written from any thread without a display.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from rover_fw.eval.firmware_trial import pair_slug
from rover_fw.eval.grid import EvalGrid, Pair
from rover_fw.eval.methods import FIRMWARE_METHODS
from rover_fw.eval.metrics import success_curve
from rover_fw.eval.tables import Evaluation
from rover_fw.runtime.report import view_box

EPS_LINES = (0.0, 0.2, 0.4, 0.6, 0.8)
CURVES = ("random_walk", "wall_bounce")  # methods also drawn as their R-vs-L curve


def _colours(methods: list[str]) -> dict[str, tuple[float, float, float, float]]:
    cmap = colormaps["tab20"]  # dark shades first, so up to ten methods differ in hue
    return {m: cmap((2 * i) % 20 + (2 * i) // 20 % 2) for i, m in enumerate(methods)}


def _eps_lines(ax: Axes, ev: Evaluation) -> None:
    if ev.eps_model is None:
        return
    rate = np.linspace(0.01, 1.0, 200)
    for eps in EPS_LINES:
        mean_l = ev.eps_model.curve(eps, rate)
        ax.plot(mean_l, rate, color="#9e9e9e", lw=0.8, ls="--", zorder=1)
        ok = np.flatnonzero(np.isfinite(mean_l) & (mean_l <= 1.0))
        if ok.size:
            k = ok[len(ok) // 2]
            ax.text(mean_l[k], rate[k], f"EPS={eps:g}", fontsize=7, color="#616161")


def draw_r_vs_l(ev: Evaluation, out: Path) -> Path:
    """Each method as a point (R, mean L); the traversal methods' whole curves as the
    failure limit rises, and the EPS lines fitted to the random walk's curve."""
    fig = Figure(figsize=(7.5, 6), dpi=110)
    ax = fig.subplots()
    _eps_lines(ax, ev)
    colours = _colours(ev.methods)
    for method in CURVES:
        samples = ev.samples(method) if method in ev.methods else None
        if samples is not None:
            rate, mean_l = success_curve(samples)
            ax.plot(mean_l, rate, color=colours[method], lw=1.0, alpha=0.6)
    for row in ev.overall:
        s = row.summary
        if not math.isfinite(s.mean_inverse_length):
            continue
        ax.plot(
            s.mean_inverse_length,
            s.success_rate,
            "o" if row.read_at is None else "D",
            color=colours[row.method],
            ms=7 if row.read_at is None else 5,
            label=row.method if row.read_at is None else None,
        )
    ax.plot([], [], "D", color="#616161", ms=5, label="read at R = 50 %, 80 %")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_xscale("log")
    ax.set_xlim(1e-3, 1.2)
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("mean inverse path length L = D_baseline / p")
    ax.set_ylabel("success rate R")
    ax.set_title(f"R vs L ({ev.eps_note})", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out)
    return out


def _draw_map(ax: Axes, grid: EvalGrid) -> None:
    occ = grid.occupancy
    h, w = grid.shape
    x0, y0 = occ.origin[0], occ.origin[1]
    extent = (x0, x0 + w * occ.resolution, y0, y0 + h * occ.resolution)
    ax.imshow(grid.walls, cmap="Greys", origin="lower", extent=extent, alpha=0.8)
    ax.set_aspect("equal")


def draw_pair(ev: Evaluation, grid: EvalGrid, pair: Pair, out: Path) -> Path:
    """One panel per method: every trial's trajectory on the map (failures in red), framed
    to hold the source, the target and every trajectory of the pair."""
    methods = [m for m in ev.methods if any(len(r.trajectory) > 1 for r in ev.of(m, pair))]
    cols = max(1, min(4, len(methods)))
    rows = max(1, math.ceil(len(methods) / cols))
    fig = Figure(figsize=(3.6 * cols, 3.4 * rows), dpi=100)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    shown = [np.asarray([pair.source_xy, pair.target_xy], dtype=float)]
    for method in methods:
        shown += [np.asarray(r.trajectory, dtype=float).reshape(-1, 2) for r in ev.of(method, pair)]
    x0, x1, y0, y1 = view_box(np.concatenate(shown))
    for ax, method in zip(axes, methods, strict=False):
        _draw_map(ax, grid)
        trials = ev.of(method, pair)
        for r in trials:
            xy = np.asarray(r.trajectory, dtype=float).reshape(-1, 2)
            colour = "#1565c0" if r.success else "#c62828"
            ax.plot(xy[:, 0], xy[:, 1], "-", color=colour, lw=0.8, alpha=max(0.15, 1 / len(trials)))
        ax.plot(*pair.source_xy, "o", color="#2e7d32", ms=6)
        ax.plot(*pair.target_xy, "*", color="#6d4c41", ms=11)
        won = sum(r.success for r in trials)
        ax.set_title(f"{method} ({won}/{len(trials)})", fontsize=8)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_xticks([])  # the map is the scale; ticks and a tight layout cost most of
        ax.set_yticks([])  # the drawing time (30 pairs on the bundled map)
    for ax in axes[len(methods) :]:
        ax.axis("off")
    fig.suptitle(f"{pair.source} -> {pair.target}", fontsize=10)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.02, top=0.9, wspace=0.05, hspace=0.15)
    fig.savefig(out)
    return out


def draw_ablation(ev: Evaluation, out: Path) -> Path | None:
    """VL-Explore against its two ablations: R, mean L and both SPLs side by side."""
    rows = {r.method: r for r in ev.overall if r.method in FIRMWARE_METHODS and r.read_at is None}
    if len(rows) < 2:
        return None
    names = [m for m in FIRMWARE_METHODS if m in rows]
    metrics = ("R", "L", "SPL (D_baseline)", "SPL (geodesic)")
    fig = Figure(figsize=(8, 4), dpi=110)
    ax = fig.subplots()
    width = 0.8 / len(names)
    for i, name in enumerate(names):
        s = rows[name].summary
        values = [s.success_rate, s.mean_inverse_length, s.spl_baseline, s.spl_geodesic]
        errors = [math.nan, s.std_inverse_length, math.nan, math.nan]  # L alone has a spread
        x = np.arange(len(metrics)) + (i - (len(names) - 1) / 2) * width
        ax.bar(
            x,
            np.nan_to_num(values),
            width,
            yerr=errors,
            capsize=3,
            label=f"{name} (n={s.trials:g})",
        )
    ax.set_xticks(np.arange(len(metrics)), metrics)
    ax.set_ylim(0, 1.05)
    ax.set_title("ablation: look-around off, familiarity fixed", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out)
    return out


def write_plots(ev: Evaluation, grid: EvalGrid, out_dir: Path) -> list[Path]:
    """``r_vs_l.png``, ``ablation.png`` (with two VL-Explore variants or more) and
    ``trajectories/<source>-<target>.png`` under ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [draw_r_vs_l(ev, out_dir / "r_vs_l.png")]
    ablation = draw_ablation(ev, out_dir / "ablation.png")
    if ablation is not None:
        written.append(ablation)
    (out_dir / "trajectories").mkdir(exist_ok=True)
    written += [
        draw_pair(
            ev, grid, pair, out_dir / "trajectories" / f"{pair_slug(pair.source, pair.target)}.png"
        )
        for pair in ev.pairs
    ]
    return written
