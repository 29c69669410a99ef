"""Draws the mission state machine from the same table the rover runs (graphviz ``dot``).

Edges are collapsed where the table says "from every moving state" (drawn from
the ``moving`` cluster's border), "to the state it interrupted" (drawn to the
cluster) or "from any state" (drawn from one ``any state`` node), so the picture
stays readable; every transition of :data:`statemachine.table.TRANSITIONS` is on it.
"""

from __future__ import annotations

import shutil
from collections import defaultdict
from pathlib import Path

import graphviz

from statemachine.table import DONE, FAILED, IDLE, MOVING, STATES, TRANSITIONS, Transition

#: The Debian/Ubuntu package that provides ``dot``.
GRAPHVIZ_PACKAGE = "graphviz"
ANY = "any state"
CLUSTER = "cluster_moving"
ANCHOR = MOVING[0]  # the cluster node that collapsed edges attach to (clipped at the border)
TERMINAL = {DONE: "#c8e6c9", FAILED: "#ffcdd2"}


class DotNotFoundError(RuntimeError):
    """Raised when graphviz's ``dot`` program is not installed."""


def _sources(t: Transition) -> tuple[str, ...]:
    src = t["source"]
    return (src,) if isinstance(src, str) else tuple(src)


def _label(t: Transition) -> str:
    guards: list[str] = []
    for key, prefix in (("conditions", ""), ("unless", "!")):
        value = t.get(key)
        if value:
            guards += [prefix + v for v in ([value] if isinstance(value, str) else value)]
    return t["trigger"] + (f" [{' & '.join(guards)}]" if guards else "")


def edges() -> list[tuple[str, str, str, dict[str, str]]]:
    """(tail, head, label, attributes) of the drawing, derived from the table."""
    moving = set(MOVING)
    out: list[tuple[str, str, str, dict[str, str]]] = []
    # resume: one transition per moving state, all from halted -> one edge to the cluster
    by_trigger_source: dict[tuple[str, str], list[str]] = defaultdict(list)
    for t in TRANSITIONS:
        if t["trigger"] == "resume":
            for s in _sources(t):
                by_trigger_source[(t["trigger"], s)].append(t["dest"])
    drawn_resume = set()
    for t in TRANSITIONS:
        label, dest, sources = _label(t), t["dest"], set(_sources(t))
        if t["trigger"] == "resume":
            (src,) = sources
            if set(by_trigger_source[("resume", src)]) == moving:
                if src not in drawn_resume:
                    drawn_resume.add(src)
                    out.append(
                        (
                            src,
                            ANCHOR,
                            f"{label}\\n(back to the state it interrupted)",
                            {"lhead": CLUSTER},
                        )
                    )
                continue
        if dest is None:  # internal: a loop on each source
            out += [(s, s, f"{label} (internal)", {}) for s in sorted(sources)]
            continue
        if sources == set(STATES) - {dest}:
            out.append((ANY, dest, label, {"style": "dashed"}))
            continue
        if moving <= sources:
            out.append((ANCHOR, dest, f"{label}\\n(any moving state)", {"ltail": CLUSTER}))
            sources -= moving
        out += [(s, dest, label, {}) for s in sorted(sources)]
    return out


def build_graph() -> graphviz.Digraph:
    g = graphviz.Digraph(
        "mission",
        graph_attr={
            "compound": "true",
            "rankdir": "TB",
            "fontname": "Helvetica",
            "label": "rover-fw mission state machine (statemachine/table.py)",
            "labelloc": "b",
            "nodesep": "0.6",
            "ranksep": "0.7",
        },
    )
    g.attr("node", shape="box", style="rounded,filled", fillcolor="#e3f2fd", fontname="Helvetica")
    g.attr("edge", fontname="Helvetica", fontsize="10")
    with g.subgraph(name=CLUSTER) as c:
        c.attr(label="moving (limits and safety halts apply)", style="dashed", fontname="Helvetica")
        for s in MOVING:
            c.node(s)
    for s in STATES:
        if s not in MOVING:
            attrs = {"fillcolor": TERMINAL[s]} if s in TERMINAL else {}
            if s == IDLE:
                attrs = {"peripheries": "2", "fillcolor": "#fff9c4"}
            g.node(s, **attrs)
    g.node(ANY, shape="plaintext", style="", fillcolor="")
    g.node("initial", shape="point", width="0.15")
    with g.subgraph() as top:
        top.attr(rank="source")
        top.node("initial")
    g.edge("initial", IDLE)
    for tail, head, label, attrs in edges():
        g.edge(tail, head, label=label, **attrs)
    return g


def render(path: str | Path) -> Path:
    """Write the diagram to ``path``; the suffix picks the format (png, svg, pdf)."""
    if shutil.which("dot") is None:
        raise DotNotFoundError(
            f"graphviz's 'dot' program is not installed: apt-get install {GRAPHVIZ_PACKAGE}"
        )
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fmt = out.suffix.lstrip(".") or "png"
    data = build_graph().pipe(format=fmt, engine="dot")
    out.write_bytes(data)
    return out
