"""One module per state behaviour, ArduPilot Rover style, all behind :class:`Mode`.

:class:`statemachine.mission.Mission` builds one of each and routes every tick to the
mode of the current state; :mod:`statemachine.modes.base` holds the interface.
"""

from statemachine.modes.base import OPERATOR, SUPERVISOR, Change, Fire, Mode, Tick
from statemachine.modes.halted import HaltedMode
from statemachine.modes.look_around import LookAroundMode
from statemachine.modes.manual import ManualMode
from statemachine.modes.navigate import NavigateMode
from statemachine.modes.stopped import StoppedMode
from statemachine.modes.target_lock import TargetLockMode
from statemachine.modes.trapped import TrappedMode

__all__ = [
    "OPERATOR",
    "SUPERVISOR",
    "Change",
    "Fire",
    "HaltedMode",
    "LookAroundMode",
    "ManualMode",
    "Mode",
    "NavigateMode",
    "StoppedMode",
    "TargetLockMode",
    "Tick",
    "TrappedMode",
]
