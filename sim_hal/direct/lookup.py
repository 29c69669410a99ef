"""How the registry's ``sim`` ESC, FC and LiDAR strings find their lockstep rig."""

from __future__ import annotations

from typing import Any

from hal.devicestring import DeviceSpec, DeviceStringError


def rig_device(spec: DeviceSpec, context: dict[str, Any], kind: str) -> Any:
    """The device of ``kind`` that the lockstep rig passed as ``rig`` in ``context`` built.

    The rig builds them (they share its world and clock and are stepped by its loop), so
    a string can only name them, not make new ones.
    """
    device = getattr(context.get("rig"), kind, None)
    if device is None:
        raise DeviceStringError(
            f"{spec.text!r}: the in-process sim {kind} belongs to a lockstep rig; build it "
            f"with build_device({kind!r}, 'sim', rig=LockstepRig(...))"
        )
    return device
