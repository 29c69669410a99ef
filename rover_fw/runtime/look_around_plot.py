"""Polar plot of one look-around, like the paper's look-around figures, for the mission log.

Bars: the binned heading score, outward (blue) where navigable, inward (red)
where not, from a reference circle at score 0. Lines: the Gaussian-smoothed
score and the score with the deviation reward and the trail penalty. Dashed rays: candidates C0, C1,
... (C0 first); stars: target sightings; the grey ray: the trap heading.
Drawing takes a few hundred ms: call it off the control thread.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from statemachine.look_around import LookAroundResult

BASE = 1.5  # radius of score 0; scores live in about [-1.5, 1.5]


def plot_look_around(result: LookAroundResult, path: str | Path, title: str = "") -> Path:
    """Write the polar plot of ``result`` to ``path`` (PNG) and return the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = plt.figure(figsize=(6.0, 6.4), dpi=110)
    ax = fig.add_subplot(projection="polar")
    try:
        _draw(ax, result)
        ax.set_title(title or _default_title(result), fontsize=10, pad=18)
        fig.savefig(out, format="png", bbox_inches="tight")
    finally:
        plt.close(fig)
    return out


def _default_title(result: LookAroundResult) -> str:
    state = "complete" if result.complete else f"ended after {math.degrees(result.turned):.0f} deg"
    return f"look-around at t={result.started:.1f} s, {result.frames} frames, {state}"


def _draw(ax: plt.Axes, r: LookAroundResult) -> None:
    width = 2 * math.pi / len(r.bin_centres)
    raw = np.nan_to_num(r.raw, nan=0.0)
    colours = np.where(raw >= 0, "tab:blue", "tab:red")
    ax.bar(
        r.bin_centres,
        raw,
        width=width * 0.9,
        bottom=BASE,
        color=colours,
        alpha=0.55,
        label="binned score (blue free, red blocked)",
    )
    closed = np.append(r.bin_centres, r.bin_centres[0])
    ax.plot(
        closed,
        BASE + np.append(r.smoothed, r.smoothed[0]),
        color="black",
        lw=1.2,
        label="Gaussian-smoothed",
    )
    if r.trap_heading is not None or r.penalty.any():
        ax.plot(
            closed,
            BASE + np.append(r.score, r.score[0]),
            color="tab:purple",
            lw=1.0,
            ls=":",
            label="with deviation reward and trail penalty",
        )
    if r.trap_heading is not None:
        ax.plot(
            [r.trap_heading, r.trap_heading],
            [0, BASE * 2],
            color="grey",
            lw=2,
            label="trap heading",
        )
    ax.plot(closed, np.full(len(closed), BASE), color="grey", lw=0.6)
    for c in r.candidates:
        if c.target:
            ax.plot([c.heading], [BASE * 1.9], marker="*", ms=16, color="goldenrod")
    for i, c in enumerate(r.candidates):
        colour = "goldenrod" if c.target else "tab:green"
        label = "candidates C0, C1, ... (gold: target seen)" if i == 0 else None
        ax.plot([c.heading, c.heading], [0, BASE * 2], ls="--", color=colour, lw=1.4, label=label)
        ax.annotate(
            f"C{i}",
            (c.heading, BASE * 2.05),
            ha="center",
            va="center",
            fontsize=11,
            fontweight="bold",
            color=colour,
        )
    ax.plot(
        [r.start_heading],
        [0.15],
        marker=(3, 0, math.degrees(r.start_heading) - 90),
        ms=12,
        color="black",
        label="start heading",
    )
    ax.set_ylim(0, BASE * 2.15)
    ax.set_yticks([BASE - 1, BASE, BASE + 1], labels=["-1", "0", "+1"], fontsize=7)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, -0.22), ncol=3, fontsize=7, frameon=False)
