"""The mission state machine, declared as data on ``transitions`` (docs/decision.md).

The runtime needs :class:`Mission` (``step`` every control tick, explicit triggers,
read-outs); :mod:`statemachine.table` holds the table and the state names;
:mod:`statemachine.modes` one behaviour per state; :mod:`statemachine.diagram` draws
the table. ``Mission`` and the records load on first use, so code that needs only the
state names (the ground-station link, teleop) does not import numpy, scipy and
``transitions`` with them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from statemachine.table import MOVING, STATES, TRANSITIONS

if TYPE_CHECKING:
    from statemachine.machine import Refusal, TransitionRecord
    from statemachine.mission import Mission

_LAZY = {
    "Mission": "statemachine.mission",
    "Refusal": "statemachine.machine",
    "TransitionRecord": "statemachine.machine",
}

__all__ = ["MOVING", "STATES", "TRANSITIONS", "Mission", "Refusal", "TransitionRecord"]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
