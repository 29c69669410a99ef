"""pymavlink on the MAVLink 2 wire protocol, imported from this one place.

pymavlink picks MAVLink 1 or 2 from the ``MAVLINK20`` environment variable when
its dialect module is loaded, so it is set before the first import; if another
module imported pymavlink earlier on MAVLink 1, the dialect is reloaded as 2.
"""

from __future__ import annotations

import os
from types import ModuleType

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # must follow the environment variable

if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":
    os.environ["MAVLINK20"] = "1"
    mavutil.set_dialect(mavutil.current_dialect)


def dialect() -> ModuleType:
    """The loaded MAVLink 2 dialect module (message ids, enums, ``MAVLink`` codec)."""
    return mavutil.mavlink


__all__ = ["dialect", "mavutil"]
