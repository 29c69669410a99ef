"""What the operator sees: the rover's telemetry and the command being sent."""

from __future__ import annotations

from rich.console import Group
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from hal.types import WHEEL_NAMES
from rover_fw.teleop.client import VehicleView
from rover_fw.teleop.drive import HELP

LINK_STALE_S = 3.0  # no HEARTBEAT for this long: the link is shown as lost


def _fmt(value: float | None, spec: str, unit: str = "") -> str:
    return "--" if value is None else f"{value:{spec}}{unit}"


def render(
    view: VehicleView,
    *,
    url: str,
    heartbeat_age: float | None,
    axes: tuple[int, int, int],
    speed: float,
    estopped: bool,
    note: str = "",
) -> Panel:
    """One frame of the teleop screen (pure: tests render it to text)."""
    if heartbeat_age is None:
        link = Text("waiting for the rover's heartbeat", style="yellow")
    elif heartbeat_age > LINK_STALE_S:
        link = Text(f"LOST ({heartbeat_age:.0f} s without heartbeat)", style="bold red")
    else:
        link = Text(f"ok (system {view.system_id})", style="green")

    table = Table.grid(padding=(0, 2))
    table.add_column(style="bold")
    table.add_column()
    table.add_row("link", link)
    table.add_row("state", Text(f"{view.state or '--'}  ({'ARMED' if view.armed else 'disarmed'})"))
    table.add_row("heading", _fmt(view.heading_deg, "d", " deg"))
    table.add_row("speed", _fmt(view.speed_m_s, ".2f", " m/s"))
    table.add_row("obstacle", _fmt(view.obstacle_m, ".2f", " m"))
    table.add_row("battery", _fmt(view.voltage, ".1f", " V"))
    rpm = "  ".join(
        f"{''.join(w[0] for w in name.split('_')).upper()} {_fmt(view.rpm.get(name), '.0f')}"
        for name in WHEEL_NAMES
    )
    table.add_row("motor rpm", rpm)  # per wheel, as its ESC reports it
    x, y, r = axes
    command = Text(f"x {x:+5d}  y {y:+5d}  r {r:+5d}   speed {round(speed * 100)}%")
    if estopped:
        command.append("   E-STOP (press m for manual)", style="bold red")
    table.add_row("command", command)
    table.add_row("ack", view.last_ack or "--")
    for text in view.texts:
        table.add_row("rover", text)
    if note:
        table.add_row("note", Text(note, style="yellow"))
    return Panel(
        Group(table, Text(HELP, style="dim")),
        title=f"rover-fw teleop  {url}",
        expand=False,
    )
