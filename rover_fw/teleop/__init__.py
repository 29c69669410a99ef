"""Keyboard teleoperation over the ground-station link (``rover-fw teleop``).

:mod:`.drive` turns key presses into MANUAL_CONTROL axes with a deadman,
:mod:`.client` is the ground-station end of the MAVLink link, :mod:`.screen`
renders what the rover reports, :mod:`.session` ties them to a terminal.
"""
