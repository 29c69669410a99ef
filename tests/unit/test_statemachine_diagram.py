"""``rover-fw diagram``: the state machine drawn from the running table (needs graphviz ``dot``)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from statemachine import diagram
from statemachine.table import MOVING, STATES, TRANSITIONS

PNG = b"\x89PNG\r\n\x1a\n"
needs_dot = pytest.mark.skipif(
    shutil.which("dot") is None,
    reason="graphviz 'dot' not installed (apt-get install graphviz, or make install as root)",
)


def _drawn_pairs() -> set[tuple[str, str, str]]:
    """(trigger, source, dest) of every table transition as the drawing covers it."""
    covered: set[tuple[str, str, str]] = set()
    for tail, head, label, attrs in diagram.edges():
        trigger = label.split(" ")[0].split("\\n")[0]
        sources = MOVING if attrs.get("ltail") else STATES if tail == diagram.ANY else (tail,)
        heads = MOVING if attrs.get("lhead") else (head,)
        covered |= {(trigger, s, h) for s in sources for h in heads}
    return covered


def test_every_transition_of_the_table_is_drawn() -> None:
    drawn = _drawn_pairs()
    for t in TRANSITIONS:
        sources = [t["source"]] if isinstance(t["source"], str) else t["source"]
        for source in sources:
            dest = t["dest"] or source
            assert (t["trigger"], source, dest) in drawn, (t["trigger"], source, dest)


def test_guards_are_labelled() -> None:
    labels = [label for _, _, label, _ in diagram.edges()]
    assert "start [look_around_enabled]" in labels
    assert "start [!look_around_enabled]" in labels
    assert any(label.startswith("resume [returns_here & halt_clear]") for label in labels)


@needs_dot
def test_render_writes_a_png(tmp_path: Path) -> None:
    out = diagram.render(tmp_path / "sub" / "machine.png")
    data = out.read_bytes()
    assert data[:8] == PNG and len(data) > 10_000


@needs_dot
def test_cli_diagram(tmp_path: Path) -> None:
    out = tmp_path / "state.png"
    run = subprocess.run(
        [sys.executable, "-m", "rover_fw", "diagram", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    assert out.read_bytes()[:8] == PNG


def test_missing_dot_is_a_clear_error(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setattr(diagram.shutil, "which", lambda name: None)
    with pytest.raises(diagram.DotNotFoundError, match="apt-get install graphviz"):
        diagram.render(tmp_path / "x.png")
    from rover_fw.cli import main

    assert main(["diagram", "--out", str(tmp_path / "x.png")]) == 2
    assert not (tmp_path / "x.png").exists()
