"""Mission report folder: trajectory over the map, state timeline, metrics in Markdown.

Figures are drawn on ``matplotlib.figure.Figure`` objects (no pyplot state), so
reports can be written from any thread without a display.

Written at the end of every ``rover-fw run`` / ``rover-fw sim`` so a person can
see what the rover did without opening the recording.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from rover_fw.runtime.contacts import CONTACT_GAP_S, ContactEpisode
from rover_fw.runtime.failsafes import LidarProximity
from statemachine.table import (
    DONE,
    FAILED,
    HALTED,
    IDLE,
    LOOK_AROUND,
    MANUAL,
    NAVIGATE,
    TARGET_LOCK,
    TRAPPED,
)

STATE_COLOURS = {
    IDLE: "#9e9e9e",
    LOOK_AROUND: "#42a5f5",
    NAVIGATE: "#66bb6a",
    TARGET_LOCK: "#ab47bc",
    TRAPPED: "#ffa726",
    HALTED: "#ef5350",
    MANUAL: "#8d6e63",
    DONE: "#26a69a",
    FAILED: "#212121",
}
#: The outcome of a mission that ended in neither terminal state (stopped, interrupted).
ABORTED = "aborted"
#: Revisits: the path is binned into square cells this wide (map frame) ...
REVISIT_CELL_M = 0.5
#: ... and a cell counts as driven before once the rover entered it more than this much
#: path earlier (a straight pass through one cell is at most its diagonal, 0.71 m)
REVISIT_RECENT_M = 1.0
#: the supervisor check whose trips are the kill-switch's halts
PROXIMITY_CHECK = LidarProximity.name
#: margin (m) around everything the trajectory plot must show
PLOT_PAD_M = 1.0


@dataclass(frozen=True)
class MapLayer:
    """An occupancy grid to draw under the trajectory (row 0 = lowest y, as in ROS).

    ``target_xy`` is where the target stands when the world knows it (simulation), so the
    recording can show it on the map from the first moment.
    """

    occupied: np.ndarray  # bool, rows x cols
    resolution: float
    origin: tuple[float, float]
    target_xy: tuple[float, float] | None = None


@dataclass
class MissionSummary:
    """Everything the report shows; filled by the runtime as the mission goes."""

    target: str
    perception_source: str
    outcome: str  # DONE, FAILED or ABORTED
    reason: str
    duration_s: float
    path_length_m: float
    decision_delay_p50_s: float
    decision_delay_p95_s: float
    decisions_per_s: float
    frames: int
    trajectory: list[tuple[float, float, float, float]] = field(default_factory=list)  # t,x,y,yaw
    transitions: list[tuple[float, str, str, str]] = field(default_factory=list)  # t,from,to,why
    supervisor_events: list[tuple[float, str, str]] = field(default_factory=list)  # t,check,why
    look_around_plots: list[str] = field(default_factory=list)  # file names in the folder
    recording: str | None = None  # the mission's MCAP file in the folder (docs/recording.md)
    target_xy: tuple[float, float] | None = None
    contacts: int = 0  # every blocked simulation step (ground truth; 0 off the simulator)
    contact_episodes: list[ContactEpisode] = field(default_factory=list)
    revisit_share: float = math.nan  # see revisit_share(); nan for a path under 1 cm
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.outcome == DONE

    @property
    def proximity_halts(self) -> int:
        """How often the LiDAR kill-switch halted the rover."""
        return sum(1 for _, check, _ in self.supervisor_events if check == PROXIMITY_CHECK)

    @property
    def halts_per_10m(self) -> float:
        """Kill-switch halts per 10 m driven (nan before 1 cm of path)."""
        if self.path_length_m < 0.01:
            return math.nan
        return 10.0 * self.proximity_halts / self.path_length_m


def path_length(points: Sequence[tuple[float, float]]) -> float:
    xy = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(xy) < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))


def revisit_share(
    points: Sequence[tuple[float, float]],
    cell_m: float = REVISIT_CELL_M,
    recent_m: float = REVISIT_RECENT_M,
) -> float:
    """Share of the path driven over cells already driven: back-and-forth, not progress.

    The path is cut into pieces of at most a quarter cell; a piece is a revisit when its
    midpoint's cell was first entered more than ``recent_m`` of path before it, so
    driving on through a cell, turning in place and creeping along a wall stay 0.
    ``nan`` for a path under 1 cm.
    """
    xy = np.asarray(points, dtype=float).reshape(-1, 2)
    seg = np.hypot(*np.diff(xy, axis=0).T) if len(xy) > 1 else np.zeros(0)
    total = float(seg.sum())
    if total < 0.01:
        return math.nan
    step = cell_m / 4.0
    s = np.concatenate([[0.0], np.cumsum(seg)])
    ends = np.unique(np.concatenate([s, np.arange(0.0, total, step)]))
    path = np.column_stack([np.interp(ends, s, xy[:, 0]), np.interp(ends, s, xy[:, 1])])
    mids = np.floor(0.5 * (path[1:] + path[:-1]) / cell_m).astype(np.int64)
    first: dict[tuple[int, int], float] = {}
    again = 0.0
    for (ix, iy), s0, length in zip(mids.tolist(), ends[:-1], np.diff(ends), strict=True):
        entered = first.setdefault((ix, iy), float(s0))
        if s0 - entered > recent_m:
            again += float(length)
    return again / total


def view_box(points: np.ndarray, pad: float = PLOT_PAD_M) -> tuple[float, float, float, float]:
    """Axis limits ``(x0, x1, y0, y1)`` that hold every point with ``pad`` around them."""
    xy = np.asarray(points, dtype=float).reshape(-1, 2)
    lo, hi = xy.min(axis=0) - pad, xy.max(axis=0) + pad
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def _draw_trajectory(summary: MissionSummary, layer: MapLayer | None, out: Path) -> None:
    fig = Figure(figsize=(7, 6), dpi=110)
    ax = fig.subplots()
    if layer is not None:
        rows, cols = layer.occupied.shape
        extent = (
            layer.origin[0],
            layer.origin[0] + cols * layer.resolution,
            layer.origin[1],
            layer.origin[1] + rows * layer.resolution,
        )
        ax.imshow(layer.occupied, cmap="Greys", origin="lower", extent=extent, alpha=0.8)
    traj = np.asarray([(x, y) for _, x, y, _ in summary.trajectory]).reshape(-1, 2)
    if len(traj):
        ax.plot(traj[:, 0], traj[:, 1], "-", color="#1565c0", lw=1.6, label="trajectory")
        ax.plot(*traj[0], "o", color="#2e7d32", ms=8, label="start")
        ax.plot(*traj[-1], "s", color="#c62828", ms=7, label="end")
    if summary.target_xy is not None:
        ax.plot(*summary.target_xy, "*", color="#6d4c41", ms=16, label="target")
    if summary.contact_episodes:
        hits = np.asarray([(e.x, e.y) for e in summary.contact_episodes])
        label = f"contact ({len(hits)} episodes)"
        ax.plot(hits[:, 0], hits[:, 1], "x", color="#d50000", ms=9, mew=2, label=label)
    shown = [traj] if summary.target_xy is None else [traj, np.asarray([summary.target_xy])]
    everything = np.concatenate(shown)
    if len(everything):  # start, target and the whole path, whatever the map's extent
        x0, x1, y0, y1 = view_box(everything)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{summary.outcome}: {summary.target!r} ({summary.perception_source})")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(out)


def _draw_timeline(summary: MissionSummary, out: Path) -> None:
    fig = Figure(figsize=(8, 2.4), dpi=110)
    ax = fig.subplots()
    spans = summary.transitions
    end = summary.duration_s
    for i, (t, _, state, _) in enumerate(spans):
        t_next = spans[i + 1][0] if i + 1 < len(spans) else end
        ax.barh(0, max(t_next - t, 1e-3), left=t, color=STATE_COLOURS.get(state, "#cccccc"))
    for t, check, _ in summary.supervisor_events:
        ax.axvline(t, color="#b71c1c", lw=0.8, ls="--")
        ax.text(t, 0.36, f" {check}", fontsize=6, va="top", color="#b71c1c")
    seen = [s for s in STATE_COLOURS if any(to == s for _, _, to, _ in spans)]
    handles = [Rectangle((0, 0), 1, 1, color=STATE_COLOURS[s]) for s in seen]
    fig.legend(handles, seen, ncol=max(1, len(seen)), fontsize=7, loc="lower center", frameon=False)
    ax.set_yticks([])
    ax.set_ylim(-0.5, 0.5)
    ax.set_xlim(0, max(end, 1e-3))
    ax.set_xlabel("mission time [s]")
    ax.set_title("state timeline", fontsize=9)
    fig.subplots_adjust(left=0.03, right=0.98, top=0.85, bottom=0.42)
    fig.savefig(out)


def _fmt(value: float, unit: str = "", scale: float = 1.0, digits: int = 2) -> str:
    return "n/a" if not math.isfinite(value) else f"{value * scale:.{digits}f}{unit}"


def _motion(m: tuple[float, float, float]) -> str:
    return f"{m[0]:+.2f}, {m[1]:+.2f}, {m[2]:+.2f}"


def _contact_lines(episodes: Sequence[ContactEpisode]) -> list[str]:
    """The contacts table: one row per episode, the command and the supervisor's view."""
    if not episodes:
        return []
    lines = [
        "## Contacts",
        "",
        "One row per episode (touches of one obstacle less than "
        f"{CONTACT_GAP_S:g} s apart); bearing: the obstacle's direction, body frame "
        "(0 ahead, 90 left); command and sent: vx, vy [m/s], yaw rate [rad/s] in the "
        'control tick before the first touch (docs/safety.md, "Contacts").',
        "",
        "| t [s] | for [s] | touches | x, y [m] | touched | bearing | cause "
        "| command | sent | nearest [m] | supervisor |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in episodes:
        v = e.view
        command = sent = nearest = "n/a"
        supervisor = "n/a"
        if v is not None:
            command, sent = _motion(v.command), _motion(v.sent)
            nearest = "none" if v.nearest_obstacle_m is None else f"{v.nearest_obstacle_m:.2f}"
            supervisor = "; ".join(v.trips) if v.halted else "moving"
        lines.append(
            f"| {e.t:.2f} | {e.duration_s:.2f} | {e.contacts} | {e.x:.2f}, {e.y:.2f} "
            f"| {e.kind} {e.name} | {round(e.bearing_deg):+d} | {e.cause} | {command} | {sent} "
            f"| {nearest} | {supervisor} |"
        )
    lines.append("")
    return lines


def write_report(summary: MissionSummary, folder: Path, layer: MapLayer | None = None) -> Path:
    """Write ``report.md``, ``trajectory.png``, ``timeline.png`` and ``summary.json``."""
    folder.mkdir(parents=True, exist_ok=True)
    _draw_trajectory(summary, layer, folder / "trajectory.png")
    _draw_timeline(summary, folder / "timeline.png")
    (folder / "summary.json").write_text(json.dumps(asdict(summary), indent=1, default=float))
    oracle_note = (
        "\n> Perception: **oracle** (simulation-only scores derived from the renderer's "
        "segmentation, with its error model), not CLIP.\n"
        if summary.perception_source == "oracle"
        else ""
    )
    rows = [
        ("outcome", f"{summary.outcome} ({summary.reason})"),
        ("target", summary.target),
        ("perception", summary.perception_source),
        ("mission time", _fmt(summary.duration_s, " s", digits=1)),
        ("path length", _fmt(summary.path_length_m, " m")),
        ("decision delay p50", _fmt(summary.decision_delay_p50_s, " ms", 1000, 1)),
        ("decision delay p95", _fmt(summary.decision_delay_p95_s, " ms", 1000, 1)),
        ("decisions per second", _fmt(summary.decisions_per_s, "", digits=1)),
        ("frames", str(summary.frames)),
        ("state transitions", str(len(summary.transitions))),
        ("supervisor trips", str(len(summary.supervisor_events))),
        ("contacts", f"{summary.contacts} in {len(summary.contact_episodes)} episodes"),
        ("revisits", _fmt(summary.revisit_share, " % of the path", 100, 1)),
        (
            "kill-switch halts per 10 m",
            f"{_fmt(summary.halts_per_10m)} ({summary.proximity_halts} halts)",
        ),
        (
            "recording",
            f"[{summary.recording}]({summary.recording})" if summary.recording else "none",
        ),
    ]
    rows += [(k, str(v)) for k, v in summary.extra.items()]
    lines = [f"# Mission report: {summary.target}", oracle_note, "| metric | value |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in rows]
    lines += [
        "",
        "## Trajectory",
        "",
        "![trajectory](trajectory.png)",
        "",
        "## State timeline",
        "",
        "![timeline](timeline.png)",
        "",
    ]
    if summary.look_around_plots:
        lines += ["## Look-arounds", ""]
        lines += [f"![look-around {i}]({name})" for i, name in enumerate(summary.look_around_plots)]
        lines.append("")
    lines += _contact_lines(summary.contact_episodes)
    if summary.transitions:
        lines += ["## Transitions", "", "| t [s] | from | to | why |", "|---|---|---|---|"]
        lines += [f"| {t:.2f} | {a} | {b} | {why} |" for t, a, b, why in summary.transitions]
        lines.append("")
    if summary.supervisor_events:
        lines += ["## Supervisor trips", "", "| t [s] | check | reason |", "|---|---|---|"]
        lines += [f"| {t:.2f} | {c} | {why} |" for t, c, why in summary.supervisor_events]
        lines.append("")
    report = folder / "report.md"
    report.write_text("\n".join(lines))
    return report
