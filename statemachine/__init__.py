"""The mission state machine, declared as data on ``transitions`` (docs/decision.md).

The runtime needs :class:`Mission` (``step`` every control tick, explicit triggers,
read-outs); :mod:`statemachine.table` holds the table; :mod:`statemachine.diagram`
draws it.
"""

from statemachine.machine import Refusal, TransitionRecord
from statemachine.mission import Mission
from statemachine.table import MOVING, STATES, TRANSITIONS

__all__ = ["MOVING", "STATES", "TRANSITIONS", "Mission", "Refusal", "TransitionRecord"]
