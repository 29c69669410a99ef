"""Ground-station link: the rover as a MAVLink 2 ground rover seen by MAVProxy or QGroundControl.

Modules, each with one job (imported one by one so loading the config stays light):

- :mod:`.endpoint`: connection strings (``udpout:127.0.0.1:14550`` ...) parsed and checked.
- :mod:`.modes`: state-machine state <-> HEARTBEAT custom_mode / base_mode, requested modes.
- :mod:`.snapshot`: :class:`TelemetrySnapshot`, what the firmware hands the link each tick.
- :mod:`.messages`: snapshot -> the MAVLink messages the link sends.
- :mod:`.manual`: MANUAL_CONTROL -> :class:`hal.types.MotionCommand`, with the deadman.
- :mod:`.signing`: loading the 32-byte MAVLink 2 signing key.
- :mod:`.link`: :class:`GcsLink`, the endpoint thread that sends and accepts.
"""
